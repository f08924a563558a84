# A pure delay of 5 ms (5 control steps at 1 kHz) between the controller and the cart.
extends: ../paper_fig3.yaml
name: delay_5ms
description: paper_fig3 with a 5 ms actuator delay
actuator:
  - {type: delay, time: 5.0e-3}
expect:                            # FAILS: 4 ms still works from here (seed 0), 5 ms diverges
  diverged: {eq: true, source: "measured: seeds 0-39 all diverge, at 0.33-0.37 s (docs/results.md)"}
  diverged_time: {lt: 0.5, source: "measured: seeds 0-39 diverge at 0.33-0.37 s (docs/results.md)"}
