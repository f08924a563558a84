# The same 5 ms delay from the small initial state of Fig. 6: it stabilizes.
extends: delay_5ms.yaml
name: delay_5ms_small
description: 5 ms actuator delay from (pi/18, 0, pi/36, 0, 0, 0)
initial_state: [pi/18, 0, pi/36, 0, 0, 0]
expect:
  status:
    eq: completed
    source: "measured: seeds 0-39 all stabilize, x1 settling at 1.43-1.83 s (docs/results.md)"
  final_abs.x1: {lt: 0.02, source: "measured: seeds 0-59 end 0.000024-0.0087 rad off (the 0.02 rad band)"}
  final_abs.x5: {lt: 0.05, source: "measured: seeds 0-59 end 0.0022-0.012 m off (the 0.05 m band)"}
