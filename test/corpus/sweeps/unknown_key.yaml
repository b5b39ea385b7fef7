# expect: trials | unknown key
name: bad
base: ../../../config/fig1.yaml
trials: 10
vary:
  controller.gamma: {uniform: [1, 10]}
success: max_abs_e_last_window <= 1e-3
