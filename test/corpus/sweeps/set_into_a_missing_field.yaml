# expect: set.plant.A.0 | is not a field of the base scenario
name: bad
base: ../../../config/fig1.yaml
set: {plant.A.0: 5}
vary: {controller.gamma: {grid: [1.0, 2.0]}}
success: max_abs_e <= 1
