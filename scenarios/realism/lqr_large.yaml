extends: ../paper_fig3.yaml
name: lqr_large
description: LQR from the paper's large initial state (pi/6, 0, pi/18, 0, 0, 0)
controller:
  type: lqr
  Q: [100, 1, 100, 1, 10, 1]
  R: 0.01
expect:                            # FAILS like the single-layer SMC of eq. (40): linear feedback
  diverged: true                   # from the linearization does not reach from pi/6
  diverged_time: {lt: 0.5}
