# expect: base.controller.gamma | must be positive
name: bad
base:
  name: inline
  scheme: of_ym
  rate: 100.0
  duration: 10.0
  plant: {model: aircraft}
  leader: {model: aircraft, k_1m: paper, reference: {preset: fig1}}
  controller: {P_m: {roots: [-1, -1]}, Lambda: {roots: [-2, -2, -2]}, Lambda_e: {roots: [-2, -2, -2]}, Gamma: 5.0, gamma: -5.0, sign_kp: -1, theta0: {nominal_scale: 1.1}, rho0: {nominal_scale: 1.1}}
vary:
  controller.Gamma: {uniform: [1, 10]}
success: max_abs_e_last_window <= 1e-3
