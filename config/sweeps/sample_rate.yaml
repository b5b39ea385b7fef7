# (d) Sample rate: the unlike leader of config/unlike_leader.yaml at 5 to 1000 Hz, under both
# designs, 120 s. The continuous design's error floor scales with the period; where does each
# design stop tracking?
name: sample_rate
description: "Rates from 5 to 1000 Hz, continuous against sampled design, unlike leader"
base: ../unlike_leader.yaml
seed: 1
set: {duration: 120.0}
vary:
  rate: {grid: [5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0]}
  controller.design: {grid: [continuous, sampled]}
success: e_last_relative <= 1e-2
