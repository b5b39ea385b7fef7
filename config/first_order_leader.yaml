# A first-order leader (G_m(s) = 2 / (s + 1.5)) and a follower of relative degree 1
# (G(s) = (s + 3) / (s^2 + 2 s + 5)), sampled at 10 Hz. No input held over each period
# gets this follower below an O(h^2) floor; the ramp hold does, and behind a first-order
# leader it also removes the slope jumps of x_m and y at the samples, with rho and a fit
# of the leader's b_m (docs/sampled_design.md, "The ramp hold"). The follower must apply
# the slope sent with u (refmrac-run sets u_hold on both nodes).
name: first_order_leader
description: "First-order leader, n* = 1 follower, sampled design with the ramp hold at 10 Hz"
scheme: of_xm
rate: 10.0
duration: 300.0
plant:
  A: [[0.0, 1.0], [-5.0, -2.0]]
  b: [0.0, 1.0]
  c: [3.0, 1.0]
leader:
  A: [[-1.5]]
  b: [2.0]
  c: [1.0]
  k_1m: [0.0]               # no loop of its own: u_m = v_m
  reference: {sine: {amplitude: 1.0, frequency: 0.4}}
controller:
  design: sampled
  u_hold: ramp              # zoh (u_k held) | ramp (u_k + u_slope (t - t_k))
  law: least_squares
  P_m: {roots: [-1]}
  Lambda: {roots: [-2]}
  Gamma: 5.0                # not used by least squares
  gamma: 5.0
  sign_kp: 1
  theta0: {nominal_scale: 1.1}
  rho0: {nominal_scale: 1.1}
