extends: ../paper_fig3.yaml
name: chattering_sat
description: boundary layer sat(S/phi), phi = 0.5
controller:
  switching: {function: sat, phi: 0.5}
expect:                            # chattering gone (3 orders of magnitude), a larger cart offset
  status: completed
  chattering_late: {lt: 5}
  final_abs.x5: {gt: 0.02}
