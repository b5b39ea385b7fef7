# An unknown leader (docs/adaptive_laws.md): the aircraft with every entry of
# A_m and b_m perturbed by up to +-5 % (uniform, numpy default_rng(1)); Figure 2's
# input v_m = 300 sin 0.3t. The follower does not know it: it starts from the nominal
# design for a leader equal to its own model and adapts by least squares.
name: unknown_leader_5_fig2
description: "Unknown +-5 % leader, Figure 2 input, least squares from the follower's own model"
scheme: of_ym
rate: 100.0
duration: 300.0
plant:
  model: aircraft
leader:
  A: [[-0.0264042, 0.132585, -12.466, -33.6123], [-0.245384, -0.795593, 227.777, -0.161589], [0.000171848, -0.00718378, -0.564969, -0.000335274], [0.0, 0.0, 0.980319, 0.0]]
  b: [0.0104886, -0.18397, -0.022285, 0.0]
  c: [0.0, 0.0, 0.0, 1.0]
  k_1m: paper
  reference: {preset: fig2}
controller:
  design: sampled                   # hold-compensated (docs/sampled_design.md)
  law: {least_squares: {P0: {prior: 0.2, noise: 1.0e-7}}}   # clean measurements; set noise to your sensor's
  P_m: {roots: [-1, -1]}
  Lambda: {roots: [-2, -2, -2]}
  Lambda_e: {roots: [-2, -2, -2]}
  Gamma: 5.0                        # not used by least squares
  gamma: 5.0
  sign_kp: -1
  theta0: {nominal_of: follower}    # theta* for a leader equal to the follower
  rho0: {nominal_of: follower}
