# Chattering vs steady-state error: the paper's discontinuous sgn(S).
extends: ../paper_fig3.yaml
name: chattering_sign
description: sgn switching (the paper)
expect:                            # smallest steady error, largest chattering
  status: completed
  final_abs.x5: {lt: 0.01}
  chattering_late: {gt: 100}
