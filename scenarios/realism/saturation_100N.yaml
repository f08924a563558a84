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
    source: "measured: of seeds 0-239, 195 diverge (81%, Wilson 95% [76%, 86%]) at 0.51-0.98 s and the other 45 settle (x1 at 2.32-3.54 s); of the 240 seeds derived from seed 0, 204 diverge (85%, [80%, 89%])"
