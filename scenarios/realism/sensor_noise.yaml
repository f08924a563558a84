# Gaussian measurement noise (seeded from the scenario seed, its own stream) and 4096-count
# encoders on the hinges; the controller evaluates its nominal f, b at the MEASURED state.
extends: ../paper_fig3.yaml
name: sensor_noise
description: paper_fig3 with noisy, quantized measurements
sensors:
  noise: {angle: 1.0e-3, rate: 1.0e-2, position: 1.0e-3}
  encoder_counts: 4096
expect:                            # stabilizes; the noise keeps x1 from staying in 0.01 rad until late
  status: completed
  final_abs.x1: {lt: 0.01}
  final_abs.x5: {lt: 0.05}
  max_abs_u: {gt: 290}
