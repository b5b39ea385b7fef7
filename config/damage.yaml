# Real-world conditions (issue #6): the elevator loses half its effectiveness
# at t = 50 s (b -> 0.5 b), with v_m = 300 as in Figure 1, over 150 s.
# The follower's controller is not told; it must re-adapt.
#
# Every other real-world option is below, commented out, with values that
# work on this scenario: uncomment one line (one of each key at a time) and
# the run still converges (test/test_config.py checks each). Every condition
# at once is config/every_condition.yaml.
name: damage
description: "Figure 1 leader; follower elevator effectiveness halved at t = 50 s"
scheme: of_ym
rate: 100.0
duration: 150.0
plant:
  model: aircraft
  x0: [0.0, 0.0, 0.0, 0.0]
  changes:
    - {at: 50.0, b_scale: 0.5}         # or A: [[...]], b: [...], c: [...]
  # noise: {std: 1.0e-4, seed: 1}                                     # white noise on the measured y (rad)
  # input_disturbance: {sine: {amplitude: 0.01, frequency: 2.0}}       # added to the elevator input (rad)
  # input_disturbance: {step: {time: 20.0, value: 0.01}}
  # input_disturbance: {noise: {std: 0.01, bandwidth: 5.0, seed: 2}}   # band-limited white noise
  # input_disturbance: {sum: [{sine: {amplitude: 0.005, frequency: 2.0}}, {step: {time: 20.0, value: 0.005}}]}
leader:
  model: aircraft
  k_1m: paper
  x0: [0.0, 0.0, 0.0, 0.0]
  reference: {preset: fig1}
  # noise: {std: 1.0e-4, seed: 2}                                     # on y_m as the follower receives it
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
  # Robust modifications (docs/conditions.md), all off by default; ||theta*|| = 1.12e4, |k_p| = 0.023 here:
  # robust: {projection: {theta_max: 2.0e+4, rho_min: 5.0e-3, rho_max: 0.5}}   # ||theta|| <= theta_max, rho bounded
  # robust: {sigma: {sigma0: 0.1, M0: 1.5e+4, M0_rho: 0.1}}                    # leakage beyond ||theta|| = M0
  # robust: {dead_zone: 2.0e-5}                                               # no adaptation while |epsilon|/m <= 2e-5
  # robust: {projection: {theta_max: 2.0e+4, rho_min: 5.0e-3, rho_max: 0.5}, sigma: {sigma0: 0.1, M0: 1.5e+4, M0_rho: 0.1}, dead_zone: 2.0e-5}
