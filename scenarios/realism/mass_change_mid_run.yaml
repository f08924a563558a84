# At t = 5 s the cart's mass doubles (a load is dropped on it); the controller is not told.
extends: ../paper_fig3.yaml
name: mass_change_mid_run
description: paper_fig3; the cart's mass doubles at t = 5 s
events:
  - {type: parameter, time: 5, perturb: {mass: {cart: 2.0}}}
expect:                            # the hierarchy absorbs it: nothing leaves its band
  status: completed
  settle_time.x1: {lt: 4}
  final_abs.x5: {lt: 0.02}
