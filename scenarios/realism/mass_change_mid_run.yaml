# At t = 5 s the cart's mass doubles (a load is dropped on it); the controller is not told.
extends: ../paper_fig3.yaml
name: mass_change_mid_run
description: paper_fig3; the cart's mass doubles at t = 5 s
events:
  - {type: parameter, time: 5, perturb: {mass: {cart: 2.0}}}
expect:                            # the hierarchy absorbs it: nothing leaves its band
  status: {eq: completed, source: "measured: seeds 0-59, every run completes"}
  settle_time.x1:
    lt: 4
    source: "measured: seeds 0-59 settle at 1.802-2.516 s, as paper_fig3: x1 stays in its band after 5 s"
  final_abs.x5: {lt: 0.02, source: "measured: seeds 0-59 end 0.0020-0.012 m off"}
