# expect: vary.leader.random.order | low 6 is above high 2
name: bad
base: ../../../config/fig1.yaml
vary:
  leader: {random: {order: [6, 2]}}
success: max_abs_e_last_window <= 1e-3
