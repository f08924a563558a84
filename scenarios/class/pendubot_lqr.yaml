# pendubot: the LQR baseline (u = -K x on MuJoCo's linearization at the origin), on the same plant,
# start and disturbance as pendubot_hsmc.yaml. Q weights the angles (and the cart/ball position)
# over the rates; R was raised until the 1 ms loop holds the gain.
name: pendubot_lqr
description: pendubot, LQR baseline, eq. (39)-type disturbance
plant: {model: ../../models/pendubot.xml}
initial_state: [pi/30, 0, pi/30, 0]   # 6 degrees, both links in line
timing: {duration: 4}
controller:
  type: lqr
  Q: [100, 1, 100, 1]
  R: 1
disturbance:
  # eq. (39)-type, scaled to this plant: d = sigma (0.0872 + 0.5 rho) on the unactuated
  # coordinate's acceleration and sigma 0.5 rho on the actuated one (link1 (the shoulder motor turns it)), as the
  # paper's d1, d2 and d3; rho ~ U[-1, 1]. sigma = 0.110 makes the bound sigma 0.5872 2% of
  # max_i |f_i| at the start, 3.24 (x2'') (the paper's 0.5872 is 0.46% of its |f1| = 127 at pi/6).
  terms:
    - {type: paper_eq39, offset: [0, 0.00964], amplitude: [0.0552, 0.0552]}
expect:
  over: {seeds: 20}
  status: {eq: completed, source: "measured: seeds 0-59, every run completed (docs/class.md)"}
  settle_time.x1: {lt: 1.0, source: "measured: seeds 0-59 settle at 0.794-0.803 s"}
  late_max_abs.x1: {lt: 0.003, source: "measured: seeds 0-59, 0.0008-0.0017 rad"}
  max_abs_u: {lt: 5.5, source: "measured: seeds 0-59, 5.139 N m (the motor's limit is 6 N m)"}
