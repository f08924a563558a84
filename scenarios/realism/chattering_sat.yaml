extends: ../paper_fig3.yaml
name: chattering_sat
description: boundary layer sat(S/phi), phi = 0.5
controller:
  switching: {function: sat, phi: 0.5}
expect:                            # chattering gone (2-3 orders of magnitude), a larger cart offset
  over: {seeds: 20}                # see chattering_sign.yaml for the 0.0165 m threshold
  status: completed
  chattering_late: {lt: 5}         # 0.80-1.07 N/s over 240 seeds (sgn: 442-464)
  late_max_abs.x5: {gt: 0.0165, rate: {ge: 0.9}}
