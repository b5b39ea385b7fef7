# expect: vary.plant.b.relative | must be below 1
name: bad
base: ../../../config/fig1.yaml
vary:
  plant.b: {relative: 1.5}
success: max_abs_e_last_window <= 1e-3
