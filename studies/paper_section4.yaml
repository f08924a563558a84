# The README's section-4 table: each of the paper's runs (the scenarios/paper_*.yaml and
# as_printed_compensator, as variants of paper_fig3) on the same 20 disturbance seeds,
# reported as median and range. The runs are 10 s, RK4 at 1 ms, bands 0.02 rad / 0.05 m.
#   hsmc-mj sweep studies/paper_section4.yaml --jobs 2      # 120 runs, about a minute
name: paper_section4
description: "The paper's section 4 over 20 seeds: HSMC with and without the compensator, eq. (18) as printed, Fig. 6 from the small state, eq. (40) from both"
base: ../scenarios/paper_fig3.yaml
seed: 2009
set:
  expect: {}
success:
  status: completed
summary_metrics: [settle_time.x1, settle_time.x3, settle_time.x5, final_abs.x5, max_abs.x5, max_abs_u, diverged_time]
axes:
  - name: scenario
    variants:
      paper_fig3: {}
      paper_fig3_no_compensator: {controller.compensator: none}
      as_printed_compensator: {controller.compensator: as_printed}
      paper_fig6_hsmc: {initial_state: [pi/18, 0, pi/36, 0, 0, 0]}
      paper_fig6_single_layer:
        initial_state: [pi/18, 0, pi/36, 0, 0, 0]
        controller: &eq40
          type: single_layer
          surface: [-2.2296, -0.0121, 3.1639, 0.1982, 0.2026, 0.2813]
          k: 1.5
          eta: 0.02
          compensator: none
      paper_single_layer_large:
        controller: *eq40
  - {key: seed, range: {start: 0, stop: 20}}
