# (e, paper start) Initial estimates: theta(0) with a random error of its own in every component, of a magnitude
# drawn per run from 0.1 % to 10 % (log-uniform), instead of the paper's uniform 1.1 theta*.
# Figure 2's input, 100 s, the paper's gains.
name: initial_estimates_paper_start
description: "Per-component errors of theta(0), 0.1-10 %, Figure 2"
base: ../fig2.yaml
seed: 11
runs: 300
set: {duration: 100.0}
vary:
  controller.theta0: {relative: {log_uniform: [0.001, 0.1]}}
success: max_abs_e_last_window <= 1e-3
