# Physics at 10 kHz, control at 1 kHz with zero-order hold between updates.
extends: ../paper_fig3.yaml
name: sampled_1kHz_over_10kHz
description: paper_fig3, physics 0.1 ms, control every 1 ms (ZOH)
timing: {timestep: 1.0e-4, control_period: 1.0e-3, duration: 5}
expect:                            # meets the paper's Fig. 3 claims at ten times its physics rate
  status: {eq: completed, source: "measured: seeds 0-59, every run completes"}
  settle_time.x1: {lt: 4, source: "measured: seeds 0-39 settle at 1.80-2.49 s, as paper_fig3 on the same seeds"}
  settle_time.x3: {lt: 4, source: "measured: seeds 0-39 settle at 1.79-1.86 s, as paper_fig3 on the same seeds"}
  settle_time.x5: {lt: 3.5, source: "measured: seeds 0-39 settle at 2.75-2.97 s, as paper_fig3 on the same seeds"}
  final_abs.x5: {lt: 0.02, source: "measured: seeds 0-39 end below 0.006 m off"}
