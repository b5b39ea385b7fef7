# expect: vary.name | names the run
name: bad
base: ../../../config/fig1.yaml
vary:
  name: {grid: [a, b]}
success: max_abs_e_last_window <= 1e-3
