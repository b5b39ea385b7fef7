# expect: set | give either model or A, b, c, not both
name: bad
base: ../../../config/fig1.yaml
set: {plant.A: [[1.0]]}
vary: {controller.gamma: {grid: [1.0, 2.0]}}
success: max_abs_e <= 1
