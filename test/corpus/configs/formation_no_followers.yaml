# expect: followers | one or more followers
# A formation: an empty followers list.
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
followers: []
