extends: ../paper_fig3.yaml
name: chattering_tanh
description: boundary layer tanh(S/phi), phi = 0.5
controller:
  switching: {function: tanh, phi: 0.5}
expect:
  status: completed
  chattering_late: {lt: 5}
  final_abs.x5: {gt: 0.02}
