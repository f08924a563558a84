# The single-layer surface designed by pole placement (Ackermann) on MuJoCo's linearization at
# the origin: these poles reproduce the paper's eq. (40) to its four printed decimals.
extends: paper_fig6_single_layer.yaml
name: single_layer_from_poles
description: single-layer SMC with C designed from the poles (-13, -9, -5+-5j, -1)
controller:
  type: single_layer
  surface: null
  poles: [-13, -9, -5+5j, -5-5j, -1]
