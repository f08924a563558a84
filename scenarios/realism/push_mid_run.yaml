# A push on the upper rod at t = 5 s, when the system is at rest upright: 20 N for 10 ms
# (an impulse of 0.2 N s) through xfrc_applied.
extends: ../paper_fig3.yaml
name: push_mid_run
description: paper_fig3 plus a 0.2 N s push on the upper rod at t = 5 s
events:
  - {type: push, time: 5, body: upper_rod, force: [20, 0, 0], duration: 0.01}
expect:                            # knocked out of the bands at 5 s, back within 3 s
  status: {eq: completed, source: "measured: seeds 0-59, every run completes"}
  settle_time.x1: {gt: 5, lt: 8, source: "measured: seeds 0-39 settle again at 6.87-7.60 s (the push at 5 s)"}
  settle_time.x5: {gt: 5, lt: 8.5, source: "measured: seeds 0-39 settle again at 7.39-7.80 s (the push at 5 s)"}
  final_abs.x1: {lt: 0.02, source: "measured: seeds 0-59 end 0.000028-0.0084 rad off (the 0.02 rad band)"}
  final_abs.x5: {lt: 0.05, source: "measured: seeds 0-59 end 0.0074-0.017 m off (the 0.05 m band)"}
