# expect: vary.controller.gamma | must be one of
name: bad
base: ../../../config/fig1.yaml
vary:
  controller.gamma: {beta: [1, 2]}
success: max_abs_e_last_window <= 1e-3
