# A leader unlike the follower: a second-order leader without zeros
# (G_m(s) = 6.1379 / (s^2 + 4.9549 s + 6.1379), DC gain 1) and the aircraft
# follower. Here theta* does not give u = u_m, so the sampling error shows;
# the sampled-data design (docs/sampled_design.md) removes most of it.
name: unlike_leader
description: "Second-order leader unlike the aircraft follower, sampled-data design"
scheme: of_ym
rate: 100.0
duration: 600.0
plant:
  model: aircraft
leader:
  A: [[0.0, 1.0], [-6.1379, -4.9549]]
  b: [0.0, 1.0]
  c: [6.1379, 0.0]
  k_1m: [0.0, 0.0]          # no loop of its own: u_m = v_m
  reference: {sine: {amplitude: 0.1, frequency: 0.4}}
controller:
  design: sampled           # continuous | sampled
  law: gradient             # the paper's (default: least_squares)
  P_m: {roots: [-1, -1]}
  Lambda: {roots: [-2, -2, -2]}
  Lambda_e: {roots: [-2]}
  Gamma: 500.0              # the recommended gains for the sampled design (docs/sampled_design.md)
  gamma: 500.0
  sign_kp: -1
  theta0: {nominal_scale: 1.1}
  rho0: {nominal_scale: 1.1}
