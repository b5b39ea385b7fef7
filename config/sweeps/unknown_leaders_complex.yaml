# (a, complex poles) Unknown leaders with lightly damped pairs: as unknown_leaders.yaml (orders 2-6,
# zeros in [-3, -0.3], gain 0.2-5 either sign, relative degree 2 up to the order, the defaults from
# {nominal_of: follower}, Figure 2's input, 100 s at 10, 20, 100 and 1000 Hz, paired), but the poles
# in complex pairs of damping 0.1-1 with natural frequencies in [0.3, 3] (an odd order adds one real
# pole in [-3, -0.3]), as an aircraft's short-period and phugoid pairs.
name: unknown_leaders_complex
description: "1,000 random leaders with complex pole pairs (damping 0.1-1) of orders 2-6, the defaults, from {nominal_of: follower}, 10-1000 Hz"
base: ../unknown_leader.yaml
seed: 20261225
runs: 1000
paired: true
set: {duration: 100.0, leader.reference: {preset: fig2}}
vary:
  rate: {grid: [10.0, 20.0, 100.0, 1000.0]}
  leader: {random: {order: [2, 6], relative_degree: [2, 6], poles: [-3.0, -0.3], zeros: [-3.0, -0.3], gain: [0.2, 5.0], damping: [0.1, 1.0]}}
success: e_last_relative <= 1e-3
