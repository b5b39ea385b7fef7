# expect: runs | must be an integer from 1 to 1000000
name: bad
base: ../../../config/fig1.yaml
runs: 5000000
vary:
  controller.gamma: {uniform: [1, 10]}
success: max_abs_e_last_window <= 1e-3
