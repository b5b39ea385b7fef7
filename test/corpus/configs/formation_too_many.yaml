# expect: followers | more than the 64 supported
# A formation: 65 followers.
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
- name: g0
  tracks: leader
  plant: {model: aircraft}
- name: g1
  tracks: leader
  plant: {model: aircraft}
- name: g2
  tracks: leader
  plant: {model: aircraft}
- name: g3
  tracks: leader
  plant: {model: aircraft}
- name: g4
  tracks: leader
  plant: {model: aircraft}
- name: g5
  tracks: leader
  plant: {model: aircraft}
- name: g6
  tracks: leader
  plant: {model: aircraft}
- name: g7
  tracks: leader
  plant: {model: aircraft}
- name: g8
  tracks: leader
  plant: {model: aircraft}
- name: g9
  tracks: leader
  plant: {model: aircraft}
- name: g10
  tracks: leader
  plant: {model: aircraft}
- name: g11
  tracks: leader
  plant: {model: aircraft}
- name: g12
  tracks: leader
  plant: {model: aircraft}
- name: g13
  tracks: leader
  plant: {model: aircraft}
- name: g14
  tracks: leader
  plant: {model: aircraft}
- name: g15
  tracks: leader
  plant: {model: aircraft}
- name: g16
  tracks: leader
  plant: {model: aircraft}
- name: g17
  tracks: leader
  plant: {model: aircraft}
- name: g18
  tracks: leader
  plant: {model: aircraft}
- name: g19
  tracks: leader
  plant: {model: aircraft}
- name: g20
  tracks: leader
  plant: {model: aircraft}
- name: g21
  tracks: leader
  plant: {model: aircraft}
- name: g22
  tracks: leader
  plant: {model: aircraft}
- name: g23
  tracks: leader
  plant: {model: aircraft}
- name: g24
  tracks: leader
  plant: {model: aircraft}
- name: g25
  tracks: leader
  plant: {model: aircraft}
- name: g26
  tracks: leader
  plant: {model: aircraft}
- name: g27
  tracks: leader
  plant: {model: aircraft}
- name: g28
  tracks: leader
  plant: {model: aircraft}
- name: g29
  tracks: leader
  plant: {model: aircraft}
- name: g30
  tracks: leader
  plant: {model: aircraft}
- name: g31
  tracks: leader
  plant: {model: aircraft}
- name: g32
  tracks: leader
  plant: {model: aircraft}
- name: g33
  tracks: leader
  plant: {model: aircraft}
- name: g34
  tracks: leader
  plant: {model: aircraft}
- name: g35
  tracks: leader
  plant: {model: aircraft}
- name: g36
  tracks: leader
  plant: {model: aircraft}
- name: g37
  tracks: leader
  plant: {model: aircraft}
- name: g38
  tracks: leader
  plant: {model: aircraft}
- name: g39
  tracks: leader
  plant: {model: aircraft}
- name: g40
  tracks: leader
  plant: {model: aircraft}
- name: g41
  tracks: leader
  plant: {model: aircraft}
- name: g42
  tracks: leader
  plant: {model: aircraft}
- name: g43
  tracks: leader
  plant: {model: aircraft}
- name: g44
  tracks: leader
  plant: {model: aircraft}
- name: g45
  tracks: leader
  plant: {model: aircraft}
- name: g46
  tracks: leader
  plant: {model: aircraft}
- name: g47
  tracks: leader
  plant: {model: aircraft}
- name: g48
  tracks: leader
  plant: {model: aircraft}
- name: g49
  tracks: leader
  plant: {model: aircraft}
- name: g50
  tracks: leader
  plant: {model: aircraft}
- name: g51
  tracks: leader
  plant: {model: aircraft}
- name: g52
  tracks: leader
  plant: {model: aircraft}
- name: g53
  tracks: leader
  plant: {model: aircraft}
- name: g54
  tracks: leader
  plant: {model: aircraft}
- name: g55
  tracks: leader
  plant: {model: aircraft}
- name: g56
  tracks: leader
  plant: {model: aircraft}
- name: g57
  tracks: leader
  plant: {model: aircraft}
- name: g58
  tracks: leader
  plant: {model: aircraft}
- name: g59
  tracks: leader
  plant: {model: aircraft}
- name: g60
  tracks: leader
  plant: {model: aircraft}
- name: g61
  tracks: leader
  plant: {model: aircraft}
- name: g62
  tracks: leader
  plant: {model: aircraft}
- name: g63
  tracks: leader
  plant: {model: aircraft}
- name: g64
  tracks: leader
  plant: {model: aircraft}
