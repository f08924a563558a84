extends: ../paper_fig3.yaml
name: chattering_tanh
description: boundary layer tanh(S/phi), phi = 0.5
controller:
  switching: {function: tanh, phi: 0.5}
expect:                            # chattering gone (2-3 orders of magnitude), a larger cart offset
  over: {seeds: 20}
  status: {eq: completed, source: "measured: seeds 0-59, every run completes"}
  chattering_late: {lt: 5, source: "measured: seeds 0-239, 0.79-1.11 N/s (sgn: 442-462)"}
  late_max_abs.x5:
    gt: 0.0165
    rate: {ge: 0.9}
    source: "measured: seeds 0-239, 0.018-0.039 m with sat or tanh, 0.006-0.015 m with sgn (chattering_sign.yaml)"
