# expect: controller.u_hold | u_hold: ramp needs design: sampled
name: fig1
description: 'Paper Figure 1: v_m = 300, output feedback using y_m'
scheme: of_ym
rate: 100.0
duration: 100.0
plant:
  model: aircraft
  x0:
  - 0.0
  - 0.0
  - 0.0
  - 0.0
leader:
  model: aircraft
  k_1m: paper
  x0:
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  reference:
    preset: fig1
controller:
  P_m:
    roots:
    - -1
    - -1
  Lambda:
    roots:
    - -2
    - -2
    - -2
  Lambda_e:
    roots:
    - -2
    - -2
    - -2
  Gamma: 5.0
  gamma: 5.0
  sign_kp: -1
  theta0:
    nominal_scale: 1.1
  rho0:
    nominal_scale: 1.1
  design: continuous
  u_hold: ramp
