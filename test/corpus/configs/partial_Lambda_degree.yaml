# expect: controller.Lambda | degree 2
name: partial_fig1
description: Partial-state feedback with y_0 = [q, theta], r_m from y_m (ps_ym), Figure
  1's input
scheme: ps_ym
rate: 100.0
duration: 100.0
plant:
  model: aircraft
  C_0:
  - q
  - theta
  x0:
  - 0.0
  - 0.0
  - 0.0
  - 0.0
leader:
  model: aircraft
  k_1m: paper
  reference:
    preset: fig1
  x0:
  - 0.0
  - 0.0
  - 0.0
  - 0.0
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
  hold: foh
