# The stepped plant's cart and rods are 20% heavier (mass and inertia); the controller keeps
# the nominal model of models/cart_double_pendulum.xml.
extends: ../paper_fig3.yaml
name: mass_plus_20
description: plant masses +20 %, controller on the nominal model
plant:
  perturb:
    mass: {cart: 1.2, lower_rod: 1.2, upper_rod: 1.2}
expect:                            # stays up, but the rods do not settle into the 0.01 rad band
  status: completed
  final_abs.x1: {lt: 0.1}
  final_abs.x5: {lt: 0.1}
  settle_time.x1: {eq: null}
