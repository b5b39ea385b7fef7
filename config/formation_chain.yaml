# A chain of four followers behind the Section 6 leader (Figure 2's input, 200 s).
# Each follower tracks the one ahead of it, knowing only its broadcast y and u:
# for follower i the unknown reference system is follower i-1's plant, driven by
# i-1's own input. The followers differ: the aircraft, the aircraft with 0.8 and
# 1.2 times the elevator effectiveness (b), and a third-order model.
# Through the nodes: refmrac-run config/formation_chain.yaml [--compose]; offline: refmrac-sim config/formation_chain.yaml.
name: formation_chain
description: "Chain of 4 unlike followers behind the paper's leader, v_m = 300 sin 0.3t"
scheme: of_ym
rate: 100.0
duration: 200.0
leader:
  model: aircraft
  k_1m: paper
  reference: {preset: fig2}
controller:                       # every follower's, unless its own entry says otherwise
  design: continuous                # the paper's design and law, as Figures 1-4 (defaults: sampled, least_squares)
  law: gradient
  P_m: {roots: [-1, -1]}
  Lambda: {roots: [-2, -2, -2]}
  Lambda_e: {roots: [-2, -2, -2]}
  Gamma: 5.0
  gamma: 5.0
  sign_kp: -1
  theta0: {nominal_scale: 1.1}    # 1.1 theta* of each pair (follower, whom it tracks)
  rho0: {nominal_scale: 1.1}
  hold: foh
followers:
  - name: f1
    tracks: leader
    plant: {model: aircraft}
  - name: f2
    tracks: f1
    plant:                        # the aircraft, elevator effectiveness x 0.8
      A: [[-0.026373, 0.12687, -12.926, -32.169], [-0.25009, -0.80174, 220.55, -0.16307],
          [0.000171, -0.00754, -0.551, -0.000334], [0.0, 0.0, 1.0, 0.0]]
      b: [0.0087096, -0.148616, -0.0183728, 0.0]
      c: [0.0, 0.0, 0.0, 1.0]
  - name: f3
    tracks: f2
    plant:                        # the aircraft, elevator effectiveness x 1.2
      A: [[-0.026373, 0.12687, -12.926, -32.169], [-0.25009, -0.80174, 220.55, -0.16307],
          [0.000171, -0.00754, -0.551, -0.000334], [0.0, 0.0, 1.0, 0.0]]
      b: [0.0130644, -0.222924, -0.0275592, 0.0]
      c: [0.0, 0.0, 0.0, 1.0]
  - name: f4
    tracks: f3
    plant:                        # -2 (s + 2) / ((s + 1)(s^2 + s + 2)): third order, n* = 2, minimum phase
      A: [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-2.0, -3.0, -2.0]]
      b: [0.0, 0.0, 1.0]
      c: [-4.0, -2.0, 0.0]
    controller:
      Lambda: {roots: [-2, -2]}   # degree n - 1 = 2 for this third-order follower
