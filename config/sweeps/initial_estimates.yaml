# (e) Initial estimates from the realistic start: the third-order leader of ../unknown_leader.yaml
# and the defaults (sampled design, least squares), theta(0) = the start {nominal_of: follower}
# with a random error of its own in every component, of a magnitude drawn per run from 0.1 % to
# 10 % (log-uniform). 100 s. initial_estimates_paper_start.yaml is the same study around the
# paper's theta* with the paper's law.
name: initial_estimates
description: "Per-component errors of the realistic start, 0.1-10 %, the defaults"
base: ../unknown_leader.yaml
seed: 11
runs: 300
set: {duration: 100.0, controller.theta0: {nominal_of: follower}}
vary:
  controller.theta0: {relative: {log_uniform: [0.001, 0.1]}}
success: e_last_relative <= 1e-3
