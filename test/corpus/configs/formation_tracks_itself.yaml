# expect: followers.f2.tracks | cycle (f2 -> f2)
# A formation: a follower that tracks itself.
name: formation_chain
description: Chain of 4 unlike followers behind the paper's leader, v_m = 300 sin 0.3t
scheme: of_ym
rate: 100.0
duration: 200.0
leader:
  model: aircraft
  k_1m: paper
  reference: {preset: fig2}
controller:
  P_m:
    roots: [-1, -1]
  Lambda:
    roots: [-2, -2, -2]
  Lambda_e:
    roots: [-2, -2, -2]
  Gamma: 5.0
  gamma: 5.0
  sign_kp: -1
  theta0: {nominal_scale: 1.1}
  rho0: {nominal_scale: 1.1}
  hold: foh
followers:
- name: f1
  tracks: leader
  plant: {model: aircraft}
- name: f2
  tracks: f2
  plant:
    A:
    - [-0.026373, 0.12687, -12.926, -32.169]
    - [-0.25009, -0.80174, 220.55, -0.16307]
    - [0.000171, -0.00754, -0.551, -0.000334]
    - [0.0, 0.0, 1.0, 0.0]
    b: [0.0087096, -0.148616, -0.0183728, 0.0]
    c: [0.0, 0.0, 0.0, 1.0]
- name: f3
  tracks: f2
  plant:
    A:
    - [-0.026373, 0.12687, -12.926, -32.169]
    - [-0.25009, -0.80174, 220.55, -0.16307]
    - [0.000171, -0.00754, -0.551, -0.000334]
    - [0.0, 0.0, 1.0, 0.0]
    b: [0.0130644, -0.222924, -0.0275592, 0.0]
    c: [0.0, 0.0, 0.0, 1.0]
- name: f4
  tracks: f3
  plant:
    A:
    - [0.0, 1.0, 0.0]
    - [0.0, 0.0, 1.0]
    - [-2.0, -3.0, -2.0]
    b: [0.0, 0.0, 1.0]
    c: [-4.0, -2.0, 0.0]
  controller:
    Lambda:
      roots: [-2, -2]
