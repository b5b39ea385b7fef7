# expect: base | is a formation
name: bad
base: ../../../config/formation_star.yaml
vary:
  controller.gamma: {uniform: [1, 10]}
success: max_abs_e_last_window <= 1e-3
