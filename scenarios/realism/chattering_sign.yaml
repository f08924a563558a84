# Chattering vs steady-state error: the paper's discontinuous sgn(S).
extends: ../paper_fig3.yaml
name: chattering_sign
description: sgn switching (the paper)
expect:                            # smallest steady error, largest chattering
  # The cart's largest |x5| in the second half separates sgn from sat and tanh (phi = 0.5):
  # over seeds 0-239, 0.0165 m lies 3.4 standard deviations above sgn's mean and 2.9 below
  # sat's (and tanh's), so it is claimed as a rate over 20 seeds.
  over: {seeds: 20}
  status: {eq: completed, source: "measured: seeds 0-59, every run completes"}
  late_max_abs.x5:
    lt: 0.0165
    rate: {ge: 0.9}
    source: "measured: seeds 0-239, 0.006-0.015 m with sgn, 0.018-0.039 m with sat or tanh (phi = 0.5)"
  chattering_late: {gt: 100, source: "measured: seeds 0-239, 442-462 N/s (sat, tanh: 0.79-1.11)"}
