extends: ../paper_fig3.yaml
name: mass_minus_20
description: plant masses -20 %, controller on the nominal model
plant:
  perturb:
    mass: {cart: 0.8, lower_rod: 0.8, upper_rod: 0.8}
expect:                            # stays up (no divergence), but far off: x1 ends ~0.35 rad off
  status: completed
  final_abs.x1: {gt: 0.1}
  settle_time.x1: {eq: null}
