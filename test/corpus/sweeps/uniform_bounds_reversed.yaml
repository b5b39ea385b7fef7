# expect: vary.controller.gamma.uniform | low 10 is above high 1
name: bad
base: ../../../config/fig1.yaml
vary:
  controller.gamma: {uniform: [10, 1]}
success: max_abs_e_last_window <= 1e-3
