# Rods 10 % longer than the model (geometry, inertia and the upper hinge move together), a
# little hinge damping and dry friction on the rail.
extends: ../paper_fig3.yaml
name: longer_rods_friction
description: paper_fig3 with rods +10 %, hinge damping and rail friction
plant:
  perturb:
    length: {lower_rod: 1.1, upper_rod: 1.1}
    damping: {hinge1: 1.0e-3, hinge2: 1.0e-3}
    rail_friction: 0.2
expect:                            # stays up; the rods settle late and the cart swings farther
  # (seeds 0..39: x1 settles at 5.7-9.3 s or not at all)
  status: {eq: completed, source: "measured: seeds 0-59, every run completes"}
  late_max_abs.x1: {gt: 0.02, source: "measured: seeds 0-39, 0.032-0.062 rad (the 0.02 rad band)"}
  max_abs.x5: {gt: 0.45, source: "measured: seeds 0-39, 0.52-0.54 m (paper_fig3: 0.37-0.38 m)"}
  final_abs.x5: {lt: 0.03, source: "measured: seeds 0-39 end 0.003-0.013 m off"}
