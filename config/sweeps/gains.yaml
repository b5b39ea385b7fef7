# (c) Gains against speed and noise: Gamma and gamma over two decades, with white noise of
# 1e-4 rad on the measured y (four noise seeds per pair), Figure 2's input, 100 s. Speed is the
# settling time to 1e-3 rad, noise sensitivity the error floor of the last 10 s.
name: gains
description: "Gamma x gamma with measurement noise: settling against the noise floor"
base: ../fig2.yaml
seed: 3
runs: 4
set: {duration: 100.0, plant.noise: {std: 1.0e-4, seed: 1}}
vary:
  controller.Gamma: {grid: [0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0]}
  controller.gamma: {grid: [0.5, 5.0, 50.0]}
  plant.noise.seed: {seed: true}
success: max_abs_e_last_window <= 2e-3
