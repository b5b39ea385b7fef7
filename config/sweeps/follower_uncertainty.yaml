# (b) Follower uncertainty: every entry of the follower's A and b off by up to +-20 % (uniform),
# with Figure 2's input, 100 s. The controller starts from the nominal design (initial: base, the
# theta* of the unperturbed aircraft), which is what an engineer has before flight; a drawn follower
# that breaks (A1) (a zero in the right half plane) is refused with the reason.
name: follower_uncertainty
description: "Follower A and b within +-20 %, Figure 2, nominal start"
base: ../fig2.yaml
seed: 7
runs: 500
initial: base
set: {duration: 100.0}
vary:
  plant.A: {relative: 0.2}
  plant.b: {relative: 0.2}
success: max_abs_e_last_window <= 1e-3
