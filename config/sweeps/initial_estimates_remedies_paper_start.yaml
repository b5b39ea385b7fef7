# (e, continued, paper start) What helps against per-component errors of theta(0): the same 50 random +-3 %
# starts (paired) under the paper's gradient law, the gradient law with per-parameter gain
# scaling (Gamma: {scaled: 5000}), and normalised least squares (docs/adaptive_laws.md; it does
# not use Gamma, so its two rows are the same runs). Figure 2, 100 s.
name: initial_estimates_remedies_paper_start
description: "Gradient, scaled gradient and least squares from the same random +-3 % starts"
base: ../fig2.yaml
seed: 11
runs: 50
paired: true
set: {duration: 100.0}
vary:
  controller.law: {grid: [gradient, least_squares]}
  controller.Gamma: {grid: [5.0, {scaled: 5000.0}]}
  controller.theta0: {relative: 0.03}
success: max_abs_e_last_window <= 1e-3
