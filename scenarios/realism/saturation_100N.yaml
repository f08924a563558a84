# The paper's run (Fig. 3) with the force limited to |u| <= 100 N (the paper's own run peaks
# near 293 N; it names input saturation as an open problem).
extends: ../paper_fig3.yaml
name: saturation_100N
description: paper_fig3 with an actuator that saturates at 100 N
actuator:
  - {type: saturation, u_max: 100}
expect:
  # On the edge: whether it stabilizes depends on the disturbance (seed 0 settles). Claimed as a
  # rate over 20 seeds: at least half diverge.
  over: {seeds: 20}
  max_abs_u: {le: 100, source: "limit: the saturation stage's u_max, 100 N (u is what the actuator applied)"}
  diverged:
    eq: true
    rate: {ge: 0.5}
    source: "measured: 199 of 240 seeds diverge (83%, Wilson 95% [78%, 87%]), at 0.5-0.74 s; the other 41 settle by 3.1 s"
