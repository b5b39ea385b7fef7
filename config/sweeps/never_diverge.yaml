# (f) Never diverge: every law under every design at every rate meets the same 100 random real-pole
# leaders of unknown_leaders.yaml (orders 2-6, relative degree 2 up to the order), from the start a
# user can compute ({nominal_of: follower}), Figure 2's input, 100 s. The paper's gradient law with
# Gamma = 5 converges slowly from such a start; what this study must show is 0 diverged runs
# (docs/adaptive_laws.md states the guarantee and its conditions).
name: never_diverge
description: "rates x laws x designs on 100 random real-pole leaders: 0 diverged"
base: ../unknown_leader.yaml
seed: 20261226
runs: 100
paired: true
set: {duration: 100.0, leader.reference: {preset: fig2}}
vary:
  rate: {grid: [10.0, 20.0, 100.0, 1000.0]}
  controller.law: {grid: [gradient, least_squares]}
  controller.design: {grid: [continuous, sampled]}
  leader: {random: {order: [2, 6], relative_degree: [2, 6], poles: [-3.0, -0.3], zeros: [-3.0, -0.3], gain: [0.2, 5.0]}}
success: e_last_relative <= 1e-3
