# acrobot: the LQR baseline (u = -K x on MuJoCo's linearization at the origin), on the same plant,
# start and disturbance as acrobot_hsmc.yaml. Q weights the angles (and the cart/ball position)
# over the rates; R was raised until the 1 ms loop holds the gain.
name: acrobot_lqr
description: acrobot, LQR baseline, eq. (39)-type disturbance
plant: {model: ../../models/acrobot.xml}
initial_state: [pi/60, 0, pi/60, 0]   # 3 degrees, both links in line (x1 = x3 = pi/60)
timing: {duration: 4}
controller:
  type: lqr
  Q: [100, 1, 100, 1]
  R: 1
disturbance:
  # eq. (39)-type, scaled to this plant: d = sigma (0.0872 + 0.5 rho) on the unactuated
  # coordinate's acceleration and sigma 0.5 rho on the actuated one (link2 (the elbow motor turns it)), as the
  # paper's d1, d2 and d3; rho ~ U[-1, 1]. sigma = 0.0225 makes the bound sigma 0.5872 2% of
  # max_i |f_i| at the start, 0.661 (x2'') (the paper's 0.5872 is 0.46% of its |f1| = 127 at pi/6).
  terms:
    - {type: paper_eq39, offset: [0.00196, 0], amplitude: [0.0113, 0.0113]}
expect:
  over: {seeds: 20}
  status: {eq: completed, source: "measured: seeds 0-59, every run completed (docs/class.md)"}
  settle_time.x1: {lt: 2.0, source: "measured: seeds 0-59 settle at 1.623-1.683 s"}
  max_abs.x3: {lt: 0.65, source: "measured: seeds 0-59, 0.552-0.554 rad"}
  late_max_abs.x1: {lt: 0.015, source: "measured: seeds 0-59, 0.0089-0.0114 rad"}
  max_abs_u: {lt: 18, source: "measured: seeds 0-59, 16.53 N m"}
