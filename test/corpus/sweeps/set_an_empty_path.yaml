# expect: set. | must be a dotted path of field names
name: bad
base: ../../../config/fig1.yaml
set: {"": 1}
vary: {controller.gamma: {grid: [1.0, 2.0]}}
success: max_abs_e <= 1
