# expect: vary.leader.random.poles | left half plane
name: bad
base: ../../../config/fig1.yaml
vary:
  leader: {random: {order: [1, 6], poles: [-1, 0.5]}}
success: max_abs_e_last_window <= 1e-3
