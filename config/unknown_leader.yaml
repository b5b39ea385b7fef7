# A leader the follower does not know: third order, a lightly damped pair of poles and a zero
# (G_m(s) = 3.38 (s + 1) / ((s + 2)(s^2 + s + 1.69)), damping 0.38, DC gain 1), followed by the
# aircraft with output feedback from y_m. The controller is built for a leader of order n_m = 3
# (Lambda_e of degree n_m - 1) and names neither its design nor its law nor its start, so it gets
# the defaults (docs/adaptive_laws.md): the sampled-data design, least squares, and the start
# theta(0), rho(0) that assumes the leader behaves like P_m's model of order n_m.
name: unknown_leader
description: "Third-order leader with a lightly damped pair, aircraft follower, the defaults"
scheme: of_ym
rate: 100.0
duration: 100.0
plant:
  model: aircraft
leader:
  A: [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-3.38, -3.69, -3.0]]
  b: [0.0, 0.0, 1.0]
  c: [3.38, 3.38, 0.0]
  k_1m: [0.0, 0.0, 0.0]     # no loop of its own: u_m = v_m
  reference: {sum: [{sine: {amplitude: 0.1, frequency: 0.3}}, {sine: {amplitude: 0.05, frequency: 0.7}}]}
controller:
  P_m: {roots: [-1, -1]}            # W_m(s) = 1/(s+1)^2: the aircraft's relative degree 2
  Lambda: {roots: [-2, -2, -2]}     # the follower's order - 1
  Lambda_e: {roots: [-2, -2]}       # n_m - 1: the order the controller is built for
  sign_kp: -1
  # theta0 and rho0 default to {nominal_of: follower}: the follower's own part of theta* and, for
  # the leader's part, an H2 fit of a leader equal to P_m's model. With a guess of the leader, give
  # it instead, of any order, as a state-space model or a transfer function:
  #   theta0: {nominal_of: {num: [3.0, 3.0], den: [1.0, 3.0, 3.5, 3.0]}}
  #   rho0: {nominal_of: {num: [3.0, 3.0], den: [1.0, 3.0, 3.5, 3.0]}}
  # (or {nominal_of: {A: [[...]], b: [...], c: [...]}}).
