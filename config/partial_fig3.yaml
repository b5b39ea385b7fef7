# Partial-state feedback (paper, Section 5): the aircraft follower measures pitch rate and pitch angle,
# y_0 = [q, theta] (n_0 = 2), with Figure 3's input and the paper's gains and initial 1.1 theta*.
# The follower's filters need n - n_0 = 2 states per filtered signal (output feedback: n - 1 = 3).
name: partial_fig3
description: "Partial-state feedback with y_0 = [q, theta], r_m from y_m (ps_ym), Figure 3's input"
scheme: ps_ym             # ps_xm | ps_ym | ps_ym0 (the three expansions of theta_3* r_m)
rate: 100.0
duration: 100.0
plant:
  model: aircraft
  C_0: [q, theta]           # y_0 = C_0 x: pitch rate and pitch angle (or a matrix of rows of 4 entries)
  x0: [0.0, 0.0, 0.0, 0.0]
leader:
  model: aircraft
  k_1m: paper
  # C_m0: [q, theta]        # ps_ym0: the leader's partial state y_m0 = C_m0 x_m (then Lambda_e: {roots: [-4, -4]})
  reference: {preset: fig3}
  x0: [0.0, 0.0, 0.0, 0.0]
controller:
  design: continuous                # the paper's design and law, as Figures 1-4 (defaults: sampled, least_squares)
  law: gradient
  P_m: {roots: [-1, -1]}
  Lambda: {roots: [-3, -3]}          # degree n - n_0 = 2 (docs/partial_state.md compares the roots)
  Lambda_e: {roots: [-2, -2, -2]}    # degree n_m - 1 = 3 (ps_ym)
  Gamma: 5.0
  gamma: 5.0
  sign_kp: -1
  theta0: {nominal_scale: 1.1}
  rho0: {nominal_scale: 1.1}
  hold: foh
