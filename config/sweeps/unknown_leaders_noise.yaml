# (a, noise) Unknown leaders under measurement noise: as unknown_leaders.yaml at 100 Hz, with white
# noise of 1e-4 of each leader's max |y_m| on the follower's y and on the y_m it receives (a fresh
# seed for each per run). Least squares takes the declared level as its noise (docs/adaptive_laws.md).
name: unknown_leaders_noise
description: "1,000 random real-pole leaders of orders 2-6, the defaults, from {nominal_of: follower}, noise 1e-4 of max |y_m| on y and y_m"
base: ../unknown_leader.yaml
seed: 20261225
runs: 1000
paired: true
set: {duration: 100.0, leader.reference: {preset: fig2}, plant.noise: {relative: 1.0e-4, seed: 1}, leader.noise: {relative: 1.0e-4, seed: 2}}
vary:
  plant.noise.seed: {seed: true}
  leader.noise.seed: {seed: true}
  leader: {random: {order: [2, 6], relative_degree: [2, 6], poles: [-3.0, -0.3], zeros: [-3.0, -0.3], gain: [0.2, 5.0]}}
success: e_last_relative <= 2e-3
