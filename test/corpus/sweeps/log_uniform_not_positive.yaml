# expect: vary.controller.gamma.log_uniform[0] | must be positive
name: bad
base: ../../../config/fig1.yaml
vary:
  controller.gamma: {log_uniform: [0, 10]}
success: max_abs_e_last_window <= 1e-3
