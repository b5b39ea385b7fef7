# expect: rate | design: sampled with u_hold: ramp at 8 Hz makes this follower's loop unstable
# The follower of design_sampled_loop_unstable.yaml at 8 Hz in state feedback (sf_ym): its loop under
# the held sampled design is stable there, under the ramp hold unstable (spectral radius 1.575) up to
# 15.6 Hz: its state x jumps in slope at every sample by b times the ramp's jump, with b unknown to the
# controller, and the prediction feeds that back (with of_ym the ramp removes y's slope jumps with rho,
# and its loop is stable at 8 Hz).
name: sampled_loop_unstable
description: "The sampled design's rate check on the follower's own loop"
scheme: sf_ym
rate: 8.0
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
  u_hold: ramp
  P_m: {roots: [-1]}
  Lambda: {roots: [-2, -2, -2]}
  Lambda_e: {roots: [-2]}
  Gamma: 5.0
  gamma: 5.0
  sign_kp: 1
  theta0: {nominal_scale: 1.0}
  rho0: {nominal_scale: 1.0}
