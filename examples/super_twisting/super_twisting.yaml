# A controller the paper does not have, plugged in from a file: the super-twisting
# (second-order) sliding-mode law on the HSMC's last layer S_n (super_twisting.py beside this
# file; docs/plugins.md). Same plant, start, disturbances, bands and
# surfaces (c, lambdas) as paper_fig3.yaml; only the reaching law differs: u is continuous.
#   hsmc-mj run examples/super_twisting/super_twisting.yaml
#   hsmc-mj check examples/super_twisting/super_twisting.yaml
extends: ../../scenarios/paper_fig3.yaml
name: super_twisting
description: super-twisting SMC on the HSMC's S_n (a plug-in), eq. (39) disturbances

controller:
  type: python
  target: super_twisting.py:SuperTwistingHSMC
  params:
    c: [184.26, 15.96, 0.72]      # the paper's slopes, eq. (3)
    lambdas: [-0.06, 0.45]        # the paper's a1, a2, eq. (7)
    k: 1.5                        # the HSMC's linear reaching gain
    alpha: 2.0                    # super-twisting gains (see super_twisting.py)
    beta: 2.0

expect:
  # seeds 0..39 measured; the HSMC of paper_fig3.yaml in brackets. chattering_late is the total
  # variation of u per second over the run's second half
  over: {seeds: 20}
  status: {eq: completed, source: "measured: seeds 0-39 all complete"}
  settle_time.x1: {lt: 4, source: "measured: seeds 0-39 settle at 1.84-2.56 s [1.80-2.49 s]"}
  settle_time.x3: {lt: 4, source: "measured: seeds 0-39 settle at 1.83-1.88 s [1.79-1.86 s]"}
  settle_time.x5: {lt: 2.5, source: "measured: seeds 0-39 settle at 1.56-1.65 s [2.75-2.97 s]"}
  final_abs.x1: {lt: 0.02, source: "measured: seeds 0-39 end 0.0001-0.0096 rad off (the band of paper_fig3.yaml)"}
  final_abs.x3: {lt: 0.02, source: "measured: seeds 0-39 end 0.0004-0.0066 rad off (the band of paper_fig3.yaml)"}
  final_abs.x5: {lt: 0.02, source: "measured: seeds 0-39 end 0.002-0.011 m off [the same]"}
  ise.cart: {lt: 0.06, source: "measured: seeds 0-39 give 0.033-0.038 [0.098-0.112]"}
  chattering_late: {lt: 20, source: "measured: seeds 0-39 give 7.1-8.4 N/s [445-461 N/s: the HSMC's sgn(S_n)]"}
