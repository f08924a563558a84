# The stepped plant's cart and rods are 20% heavier (mass and inertia); the controller keeps
# the nominal model of models/cart_double_pendulum.xml.
extends: ../paper_fig3.yaml
name: mass_plus_20
description: plant masses +20 %, controller on the nominal model
plant:
  perturb:
    mass: {cart: 1.2, lower_rod: 1.2, upper_rod: 1.2}
expect:                            # stays within the limits but never settles: a sustained swing
  # of the lower rod with an amplitude of about 34 degrees; the last sample (|x1| = 0.011-0.036 rad at
  # 10 s) hides it, and so may settle_time, when the swing's last few samples fall in the band
  status: {eq: completed, source: "measured: seeds 0-59, every run completes"}
  late_max_abs.x1: {gt: 0.4, source: "measured: seeds 0-39, 0.596-0.599 rad"}
  late_max_abs.x5: {gt: 0.1, source: "measured: seeds 0-59, 0.148-0.175 m"}
