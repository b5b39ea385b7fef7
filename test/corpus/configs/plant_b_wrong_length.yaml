# expect: plant.b | entries
name: fig1
description: 'Paper Figure 1: v_m = 300, output feedback using y_m'
scheme: of_ym
rate: 100.0
duration: 100.0
plant:
  A:
  - - -0.026373
    - 0.12687
    - -12.926
    - -32.169
  - - -0.25009
    - -0.80174
    - 220.55
    - -0.16307
  - - 0.000171
    - -0.00754
    - -0.551
    - -0.000334
  - - 0.0
    - 0.0
    - 1.0
    - 0.0
  b:
  - 0.010887
  - -0.18577
  - -0.022966
  c:
  - 0.0
  - 0.0
  - 0.0
  - 1.0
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
  hold: foh
