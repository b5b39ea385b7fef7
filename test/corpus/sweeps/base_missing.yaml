# expect: base | no such scenario file
name: bad
base: ../../../config/nothere.yaml
vary:
  controller.gamma: {uniform: [1, 10]}
success: max_abs_e_last_window <= 1e-3
