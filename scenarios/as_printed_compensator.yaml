# What eq. (18) does when taken literally: u_cn = sum(w_r dbar_r) / sum(w_r b_r) has no sign
# and cannot bound a disturbance of either sign. The pendulums still become upright, but the
# constant offset it adds leaves the cart about 0.7 m from the origin after 10 s.
extends: paper_fig3.yaml
name: as_printed_compensator
description: HSMC with eq. (18) as printed, from (pi/6, 0, pi/18, 0, 0, 0)
controller:
  compensator: as_printed
expect:
  over: {seeds: 20}                        # on every one of 20 derived seeds
  status: {eq: completed, source: "measured: seeds 0-59, every run completes"}
  final_abs.x1:
    lt: 0.02
    source: "measured: seeds 0-59 end 0.000043-0.0057 rad off (the 0.02 rad band of paper_fig3.yaml)"
  final_abs.x3:
    lt: 0.02
    source: "measured: seeds 0-59 end 0.00010-0.0052 rad off (the 0.02 rad band of paper_fig3.yaml)"
  final_abs.x5: {gt: 0.5, source: "measured: seeds 0-39 end 0.70-0.73 m off (paper_fig3: 0.002-0.011 m)"}
