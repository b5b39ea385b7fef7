# (e, continued) The laws from the realistic start: the same 50 random +-3 % errors of the start
# {nominal_of: follower} (paired) for the third-order leader of ../unknown_leader.yaml under the
# paper's gradient law, the gradient law with per-parameter gain scaling (Gamma: {scaled: 5000}),
# and least squares (it does not use Gamma, so its two rows are the same runs). The sampled design
# (the default), 100 s. initial_estimates_remedies_paper_start.yaml starts around the paper's theta*.
name: initial_estimates_remedies
description: "Gradient, scaled gradient and least squares from the same random +-3 % errors of the realistic start"
base: ../unknown_leader.yaml
seed: 11
runs: 50
paired: true
set: {duration: 100.0, controller.theta0: {nominal_of: follower}}
vary:
  controller.law: {grid: [gradient, least_squares]}
  controller.Gamma: {grid: [5.0, {scaled: 5000.0}]}
  controller.theta0: {relative: 0.03}
success: e_last_relative <= 1e-3
