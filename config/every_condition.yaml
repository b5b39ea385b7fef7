# Every real-world condition at once: config/damage.yaml with each of its
# options on. The elevator loses half its effectiveness at t = 50 s; y and
# y_m arrive with white noise; a sine and a step act on the elevator; the
# unified law runs with projection, switching sigma and a dead zone. The
# controller is told none of it. Over 150 s the error settles below 1e-3
# rad again after the damage (test/test_config.py).
name: every_condition
description: "damage at 50 s, noise on y and y_m, input disturbance, all three robust modifications"
scheme: of_ym
rate: 100.0
duration: 150.0
plant:
  model: aircraft
  x0: [0.0, 0.0, 0.0, 0.0]
  changes:
    - {at: 50.0, b_scale: 0.5}
  noise: {std: 1.0e-4, seed: 1}
  input_disturbance: {sum: [{sine: {amplitude: 0.005, frequency: 2.0}}, {step: {time: 20.0, value: 0.005}}]}
leader:
  model: aircraft
  k_1m: paper
  x0: [0.0, 0.0, 0.0, 0.0]
  reference: {preset: fig1}
  noise: {std: 1.0e-4, seed: 2}
controller:
  design: continuous                # the paper's design and law, as Figures 1-4 (defaults: sampled, least_squares)
  law: gradient
  P_m: {roots: [-1, -1]}
  Lambda: {roots: [-2, -2, -2]}
  Lambda_e: {roots: [-2, -2, -2]}
  Gamma: 5.0
  gamma: 5.0
  sign_kp: -1
  theta0: {nominal_scale: 1.1}
  rho0: {nominal_scale: 1.1}
  hold: foh
  robust:
    projection: {theta_max: 2.0e+4, rho_min: 5.0e-3, rho_max: 0.5}
    sigma: {sigma0: 0.1, M0: 1.5e+4, M0_rho: 0.1}
    dead_zone: 2.0e-5
