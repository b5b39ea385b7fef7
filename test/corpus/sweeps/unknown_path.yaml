# expect: vary.controller.Gama | no such field in the base scenario
name: bad
base: ../../../config/fig1.yaml
vary:
  controller.Gama: {grid: [1, 5]}
success: max_abs_e_last_window <= 1e-3
