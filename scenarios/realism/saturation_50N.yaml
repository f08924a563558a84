extends: ../paper_fig3.yaml
name: saturation_50N
description: paper_fig3 with an actuator that saturates at 50 N
actuator:
  - {type: saturation, u_max: 50}
expect:                            # FAILS: the lower rod falls past horizontal within 0.3 s
  diverged: true
  diverged_time: {lt: 0.3}
  max_abs_u: {le: 50}
