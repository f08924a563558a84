# Gaussian measurement noise (seeded from the scenario seed, its own stream) and 4096-count
# encoders on the hinges; the controller evaluates its nominal f, b at the MEASURED state.
extends: ../paper_fig3.yaml
name: sensor_noise
description: paper_fig3 with noisy, quantized measurements
sensors:
  noise: {angle: 1.0e-3, rate: 1.0e-2, position: 1.0e-3}
  encoder_counts: 4096
expect:                            # stabilizes, the rods wander a little wider than without noise
  status: completed                # (seeds 0..39: late max |x1| 0.009-0.016 rad vs 0.006-0.012;
  settle_time.x1: {lt: 4}          # settles at 1.79-2.56 s; the force's peak varies with the
  late_max_abs.x1: {lt: 0.03}      # noise, 278-321 N vs 293 N)
  final_abs.x5: {lt: 0.05}
