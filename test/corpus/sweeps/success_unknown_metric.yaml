# expect: success | unknown metric
name: bad
base: ../../../config/fig1.yaml
vary:
  controller.gamma: {uniform: [1, 10]}
success: max_e <= 1e-3
