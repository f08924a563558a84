extends: ../paper_fig3.yaml
name: saturation_50N
description: paper_fig3 with an actuator that saturates at 50 N
actuator:
  - {type: saturation, u_max: 50}
expect:                            # FAILS: the lower rod falls past horizontal
  diverged: {eq: true, source: "measured: seeds 0-39 all diverge (docs/results.md)"}
  diverged_time: {lt: 0.3, source: "measured: seeds 0-39 diverge at 0.24 s (docs/results.md)"}
  max_abs_u: {le: 50, source: "limit: the saturation stage's u_max, 50 N (u is what the actuator applied)"}
