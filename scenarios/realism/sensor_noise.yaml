# Gaussian measurement noise (seeded from the scenario seed, its own stream) and 4096-count
# encoders on the hinges; the controller evaluates its nominal f, b at the MEASURED state.
extends: ../paper_fig3.yaml
name: sensor_noise
description: paper_fig3 with noisy, quantized measurements
sensors:
  noise: {angle: 1.0e-3, rate: 1.0e-2, position: 1.0e-3}
  encoder_counts: 4096
expect:                            # stabilizes, the rods wander a little wider than without noise
  # (the force's peak varies with the noise: seeds 0..39 give 278-321 N, against 293 N)
  status: {eq: completed, source: "measured: seeds 0-59, every run completes"}
  settle_time.x1: {lt: 4, source: "measured: seeds 0-39 settle at 1.79-2.56 s"}
  late_max_abs.x1: {lt: 0.03, source: "measured: seeds 0-39, 0.009-0.016 rad (paper_fig3: 0.006-0.012 rad)"}
  final_abs.x5: {lt: 0.05, source: "measured: seeds 0-59 end 0.0018-0.015 m off (the 0.05 m band)"}
