extends: ../paper_fig3.yaml
name: mass_minus_20
description: plant masses -20 %, controller on the nominal model
plant:
  perturb:
    mass: {cart: 0.8, lower_rod: 0.8, upper_rod: 0.8}
expect:                            # stays within the limits but never settles: the lower rod
  # keeps swinging about 42 degrees each way, and the cart with it
  status: {eq: completed, source: "measured: seeds 0-59, every run completes"}
  late_max_abs.x1: {gt: 0.5, source: "measured: seeds 0-39, 0.742-0.748 rad"}
  late_max_abs.x5: {gt: 0.3, source: "measured: seeds 0-59, 0.679-0.712 m"}
