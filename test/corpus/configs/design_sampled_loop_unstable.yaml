# expect: rate | design: sampled at 5 Hz makes this follower's loop unstable
# A follower of relative degree 1, k_p Z(s)/P(s): poles -1.44, -1.03, -0.92, -0.31, zeros -2.66,
# -2.28 +- 0.58j (as fast as the filters; at theta* they are poles of the loop, Lambda Z_p P_m),
# k_p = 4.03. Its loop under the sampled design at theta* has spectral radius 1.033 at 5 Hz (0.82
# with the continuous design); stable from 6.25 Hz.
name: sampled_loop_unstable
description: "The sampled design's rate check on the follower's own loop"
scheme: of_ym
rate: 5.0
duration: 60.0
plant:
  A: [[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [-0.42300864, -2.52878, -4.8065, -3.7]]
  b: [0, 0, 0, 1]
  c: [59.33194904, 71.187532, 29.0966, 4.03]
leader:
  A: [[0.0, 1.0], [-6.1379, -4.9549]]
  b: [0.0, 1.0]
  c: [6.1379, 0.0]
  k_1m: [0.0, 0.0]
  reference: {sine: {amplitude: 0.1, frequency: 0.4}}
controller:
  design: sampled
  law: gradient          # the loop at theta*: the paper's law
  P_m: {roots: [-1]}
  Lambda: {roots: [-2, -2, -2]}
  Lambda_e: {roots: [-2]}
  Gamma: 5.0
  gamma: 5.0
  sign_kp: 1
  theta0: {nominal_scale: 1.0}
  rho0: {nominal_scale: 1.0}
