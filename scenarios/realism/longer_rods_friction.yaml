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
expect:                            # stays up; x1 settles only at the very end
  status: completed
  final_abs.x1: {lt: 0.01}
  final_abs.x5: {lt: 0.02}
  settle_time.x1: {gt: 5}
