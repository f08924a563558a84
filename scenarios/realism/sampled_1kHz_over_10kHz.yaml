# Physics at 10 kHz, control at 1 kHz with zero-order hold between updates.
extends: ../paper_fig3.yaml
name: sampled_1kHz_over_10kHz
description: paper_fig3, physics 0.1 ms, control every 1 ms (ZOH)
timing: {timestep: 1.0e-4, control_period: 1.0e-3, duration: 5}
expect:                            # indistinguishable from control at every 1 ms physics step
  status: completed
  settle_time.x1: {approx: 2.703, tol: 0.05}
  final_abs.x5: {lt: 0.02}
