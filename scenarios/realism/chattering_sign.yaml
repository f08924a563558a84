# Chattering vs steady-state error: the paper's discontinuous sgn(S).
extends: ../paper_fig3.yaml
name: chattering_sign
description: sgn switching (the paper)
expect:                            # smallest steady error, largest chattering
  # The cart's largest |x5| in the second half separates sgn from sat and tanh (phi = 0.5):
  # 0.0165 m lies 3.7 standard deviations above sgn's mean and 3 below sat's, so it is claimed
  # as a rate over 20 seeds.
  over: {seeds: 20}
  status: {eq: completed, source: "measured: seeds 0-59, every run completes"}
  late_max_abs.x5:
    lt: 0.0165
    rate: {ge: 0.9}
    source: "measured: over 240 seeds 0.006-0.015 m with sgn, 0.018-0.042 m with sat or tanh (phi = 0.5)"
  chattering_late: {gt: 100, source: "measured: 442-464 N/s over 240 seeds (sat, tanh: 0.80-1.07)"}
