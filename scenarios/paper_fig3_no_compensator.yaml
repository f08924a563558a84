# Fig. 3, dashed curves: the same hierarchical controller without the lumped compensator.
# The pendulums still become upright, but the cart does not come back as close to the origin.
extends: paper_fig3.yaml
name: paper_fig3_no_compensator
description: HSMC without the compensator, from (pi/6, 0, pi/18, 0, 0, 0)
controller:
  compensator: none
expect:
  status: completed
  settle_time.x1: {lt: 5}
  settle_time.x3: {lt: 5}
  final_abs.x1: {lt: 0.02}
  final_abs.x3: {lt: 0.02}
  # the cart swings out farther and returns later than with the compensator (paper_fig3:
  # max |x5| ~0.37 m, ISE ~0.10 m^2 s, settles in ~2.9 s; tests/test_paper_claims.py compares
  # the final cart offsets of the two over several seeds)
  max_abs_x5: {gt: 0.42}
  ise.cart: {gt: 0.2}
  settle_time.x5: {gt: 3.5}
