# Fig. 6, hierarchical controller with the compensator, from the small initial state.
extends: paper_fig3.yaml
name: paper_fig6_hsmc
description: HSMC + robust compensator from (pi/18, 0, pi/36, 0, 0, 0)
initial_state: [pi/18, 0, pi/36, 0, 0, 0]
expect:
  over: {seeds: 20}                        # on every one of 20 derived seeds
  status: completed
  settle_time.x1: {lt: 4}
  settle_time.x3: {lt: 4}
  final_abs.x5: {lt: 0.02}
  max_abs_x5: {lt: 0.07}                   # moves the cart a shorter distance than single-layer
