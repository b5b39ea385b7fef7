# Section 6 of the paper, Figure 2: v_m = 300 sin 0.3t.
# Leader and follower are the same aircraft (A_a, b_a, c_a); the leader flies
# its LQR loop u_m = k_1m^T x_m + v_m, and the follower's output feedback
# adaptive controller (Section 4.2) sees only y_m and u_m.
name: fig2
description: "Paper Figure 2: v_m = 300 sin 0.3t, output feedback using y_m"
scheme: of_ym            # sf_xm | sf_ym | of_xm | of_ym
rate: 100.0              # Hz, one sample every 10 ms
duration: 100.0          # s
plant:                   # the follower
  model: aircraft        # or A: [[...]], b: [...], c: [...]
  x0: [0.0, 0.0, 0.0, 0.0]
leader:
  model: aircraft
  k_1m: paper            # printed LQR gain; or a list; or {lqr: {Q: [[...]], R: r}}
  x0: [0.0, 0.0, 0.0, 0.0]
  reference: {preset: fig2}   # constant | sine | step | sum | preset
controller:
  design: continuous     # the paper's: its filters in continuous time (default: sampled)
  law: gradient          # the paper's law (4.19)-(4.20) (default: least_squares, docs/adaptive_laws.md)
  P_m: {roots: [-1, -1]}            # W_m(s) = 1/(s+1)^2
  Lambda: {roots: [-2, -2, -2]}     # (s+2)^3
  Lambda_e: {roots: [-2, -2, -2]}   # (s+2)^3
  Gamma: 5.0             # Gamma = 5 I
  gamma: 5.0
  sign_kp: -1            # sign of k_p, assumed known (A1)
  theta0: {nominal_scale: 1.1}   # theta(0) = 1.1 theta*
  rho0: {nominal_scale: 1.1}     # rho(0) = 1.1 rho*
  hold: foh              # hold of sampled y, y_m, x, x_m in the filters (u, u_m: exact ZOH)
