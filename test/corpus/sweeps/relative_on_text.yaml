# expect: vary.scheme | a relative perturbation needs numbers
name: bad
base: ../../../config/fig1.yaml
vary:
  scheme: {relative: 0.1}
success: max_abs_e_last_window <= 1e-3
