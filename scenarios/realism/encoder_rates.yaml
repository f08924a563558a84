# No tachometers: the rates are estimated from 4096-count encoder readings, the backward
# difference over the 1 ms control period through a 5 ms low-pass (the "dirty derivative").
# One count is 1.5 mrad, so a raw difference steps by 1.5 rad/s: unfiltered, the controller
# chatters five times harder and x1 ends 0.044 rad off; filtered, it ends 0.016 rad off, still
# outside its 0.01 rad band. With 65 536 counts and a 2 ms filter x1 settles at 9.4 s.
extends: ../paper_fig3.yaml
name: encoder_rates
description: paper_fig3 with rates differenced from 4096-count encoders through a 5 ms filter
sensors:
  encoder_counts: 4096
  rates: difference
  rate_filter: 5.0e-3
expect:                            # stays up, but the quantized rates keep x1 out of its band
  status: completed
  final_abs.x1: {lt: 0.03, gt: 0.01}
  final_abs.x5: {lt: 0.05}
  settle_time.x1: {eq: null}
