# The LQR baseline on MuJoCo's linearization, from the small state of Fig. 6.
extends: ../paper_fig6_hsmc.yaml
name: lqr_small
description: LQR (Q = diag(100, 1, 100, 1, 10, 1), R = 0.01) from (pi/18, 0, pi/36, 0, 0, 0)
controller:
  type: lqr
  Q: [100, 1, 100, 1, 10, 1]
  R: 0.01
expect:
  status: completed
  settle_time.x1: {lt: 2}
  final_abs.x1: {lt: 0.02}
  max_abs_u: {lt: 30}
