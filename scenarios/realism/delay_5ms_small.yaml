# The same 5 ms delay from the small initial state of Fig. 6: it stabilizes.
extends: delay_5ms.yaml
name: delay_5ms_small
description: 5 ms actuator delay from (pi/18, 0, pi/36, 0, 0, 0)
initial_state: [pi/18, 0, pi/36, 0, 0, 0]
expect:
  status: completed
  final_abs.x1: {lt: 0.02}
  final_abs.x5: {lt: 0.05}
