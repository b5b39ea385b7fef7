# (a, paper start) Unknown leaders: 1,000 random leaders of orders 1-6 (stable poles and zeros in [-3, -0.3],
# gain 0.2-5 either sign, relative degree 2 up to the order, as (A2) needs for the aircraft's n* = 2),
# each tracked by the aircraft with the paper's of_ym, under the continuous and the sampled design
# (paired: both designs meet the same 1,000 leaders). Figure 2's input, 100 s at 100 Hz.
# The start is the paper's 1.1 theta* of each pair, which a user cannot know, and the law the paper's
# gradient law (fig2.yaml names both): this study is of the designs, not of the start; unknown_leaders.yaml
# starts where a user can.
# (an order-1 leader is refused: its relative degree cannot reach the aircraft's 2).
name: unknown_leaders_paper_start
description: "1,000 random leaders of orders 1-6 from 1.1 theta*, continuous against sampled design"
base: ../fig2.yaml
seed: 20261215
runs: 1000
paired: true
set: {duration: 100.0}
vary:
  controller.design: {grid: [continuous, sampled]}
  leader: {random: {order: [1, 6], relative_degree: [2, 6], poles: [-3.0, -0.3], zeros: [-3.0, -0.3], gain: [0.2, 5.0]}}
success: e_last_relative <= 1e-2
