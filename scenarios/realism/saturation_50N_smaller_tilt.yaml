# 50 N suffices from 0.8 of the paper's initial tilt, (0.8 pi/6, 0, 0.8 pi/18, 0, 0, 0) =
# (24 deg, 8 deg); from 0.85 of it the run diverges (found by bisection on the factor).
extends: saturation_50N.yaml
name: saturation_50N_smaller_tilt
description: 50 N saturation from 0.8 of the paper's initial tilt
initial_state: [0.8*pi/6, 0, 0.8*pi/18, 0, 0, 0]
expect:
  status: {eq: completed, source: "measured: seeds 0-39 all stabilize (docs/results.md)"}
  max_abs_u: {le: 50, source: "limit: the saturation stage's u_max, 50 N (u is what the actuator applied)"}
  settle_time.x1: {lt: 4, source: "measured: seeds 0-39 settle at 1.87-2.59 s (docs/results.md)"}
  final_abs.x1: {lt: 0.02, source: "measured: seeds 0-59 end 0.000094-0.0089 rad off (the 0.02 rad band)"}
