# The LQR baseline on MuJoCo's linearization, from the small state of Fig. 6.
extends: ../paper_fig6_hsmc.yaml
name: lqr_small
description: LQR (Q = diag(100, 1, 100, 1, 10, 1), R = 0.01) from (pi/18, 0, pi/36, 0, 0, 0)
controller:
  type: lqr
  Q: [100, 1, 100, 1, 10, 1]
  R: 0.01
expect:
  status: {eq: completed, source: "measured: seeds 0-59, every run completes"}
  settle_time.x1: {lt: 2, source: "measured: seeds 0-39 settle at 0.52-0.74 s (docs/results.md)"}
  final_abs.x1: {lt: 0.02, source: "measured: seeds 0-59 end 0.00012-0.0044 rad off (the 0.02 rad band)"}
  max_abs_u: {lt: 30, source: "measured: seeds 0-39 peak at 23 N (docs/results.md)"}
