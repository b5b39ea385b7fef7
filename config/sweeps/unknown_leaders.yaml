# (a) Unknown leaders, as a user meets them: 1,000 random leaders of orders 2-6 with real poles
# (stable poles and zeros in [-3, -0.3], gain 0.2-5 either sign, relative degree 2 up to the order,
# as (A2) needs for the aircraft's n* = 2), each tracked by the aircraft with of_ym from the start a
# user can compute ({nominal_of: follower}, the default) with the default design and law
# (../unknown_leader.yaml names neither). Figure 2's input, 100 s, at 10, 20, 100 and 1000 Hz
# (paired: every rate meets the same 1,000 leaders). unknown_leaders_paper_start.yaml is the study
# of the designs from the paper's 1.1 theta*.
name: unknown_leaders
description: "1,000 random real-pole leaders of orders 2-6, the defaults, from {nominal_of: follower}, 10-1000 Hz"
base: ../unknown_leader.yaml
seed: 20261225
runs: 1000
paired: true
set: {duration: 100.0, leader.reference: {preset: fig2}}
vary:
  rate: {grid: [10.0, 20.0, 100.0, 1000.0]}
  leader: {random: {order: [2, 6], relative_degree: [2, 6], poles: [-3.0, -0.3], zeros: [-3.0, -0.3], gain: [0.2, 5.0]}}
success: e_last_relative <= 1e-3
