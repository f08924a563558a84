# No tachometers: the rates are estimated from 4096-count encoder readings, the backward
# difference over the 1 ms control period through a 5 ms low-pass (the "dirty derivative").
# One count is 1.5 mrad, so a raw difference steps by 1.5 rad/s: unfiltered, the controller
# chatters five times harder; filtered, x1 keeps wandering about twice as wide as with exact
# rates over the second half of the run (late_max_abs.x1 below), so it leaves its 0.02 rad band
# until late or never.
extends: ../paper_fig3.yaml
name: encoder_rates
description: paper_fig3 with rates differenced from 4096-count encoders through a 5 ms filter
sensors:
  encoder_counts: 4096
  rates: difference
  rate_filter: 5.0e-3
expect:                            # stays up, but the quantized rates keep x1 wandering wider
  status: {eq: completed, source: "measured: seeds 0-59, every run completes"}
  late_max_abs.x1:
    gt: 0.015
    lt: 0.05
    source: "measured: seeds 0-39, 0.022-0.030 rad (paper_fig3: 0.006-0.012 rad)"
  final_abs.x5: {lt: 0.05, source: "measured: seeds 0-59 end 0.0019-0.021 m off (the 0.05 m band)"}
