extends: ../paper_fig3.yaml
name: mass_minus_20
description: plant masses -20 %, controller on the nominal model
plant:
  perturb:
    mass: {cart: 0.8, lower_rod: 0.8, upper_rod: 0.8}
expect:                            # stays within the limits but never settles: the lower rod
  status: completed                # keeps swinging 0.74 rad (42 deg) each way, the cart 0.6-0.7 m
  late_max_abs.x1: {gt: 0.5}       # (seeds 0..39: late max |x1| 0.742-0.748 rad)
  late_max_abs.x5: {gt: 0.3}
