# The paper's run (Fig. 3) with the force limited to |u| <= 100 N (the paper's own run peaks
# near 293 N; it names input saturation as an open problem).
extends: ../paper_fig3.yaml
name: saturation_100N
description: paper_fig3 with an actuator that saturates at 100 N
actuator:
  - {type: saturation, u_max: 100}
expect:                            # still stabilizes, a little slower, the cart swings farther
  status: completed
  max_abs_u: {le: 100}
  settle_time.x1: {lt: 4}
  final_abs.x1: {lt: 0.01}
  max_abs.x5: {gt: 0.4}
