# reaction_wheel: the LQR baseline (u = -K x on MuJoCo's linearization at the origin), on the same plant,
# start and disturbance as reaction_wheel_hsmc.yaml. Q weights the angles (and the cart/ball position)
# over the rates; R was raised until the 1 ms loop holds the gain (R = 1 diverges within 16 ms here).
name: reaction_wheel_lqr
description: reaction_wheel, LQR baseline, eq. (39)-type disturbance
plant: {model: ../../models/reaction_wheel.xml}
initial_state: [pi/30, 0, 0, 0]   # the pendulum 6 degrees from upright, the wheel at rest
timing: {duration: 4}
# x3 is a rotor angle (hsmc:kinds in the model: rotor): it turns freely, no divergence limit
controller:
  type: lqr
  Q: [100, 1, 1, 1]
  R: 1000
disturbance:
  # eq. (39)-type, scaled to this plant: d = sigma (0.0872 + 0.5 rho) on the unactuated
  # coordinate's acceleration and sigma 0.5 rho on the actuated one (wheel), as the
  # paper's d1, d2 and d3; rho ~ U[-1, 1]. sigma = 0.186 makes the bound sigma 0.5872 2% of
  # max_i |f_i| at the start, 5.47 (x2'') (the paper's 0.5872 is 0.46% of its |f1| = 127 at pi/6).
  terms:
    - {type: paper_eq39, offset: [0.0162, 0], amplitude: [0.0931, 0.0931]}
expect:
  over: {seeds: 20}
  status: {eq: completed, source: "measured: seeds 0-59, every run completed (docs/class.md)"}
  settle_time.x1: {lt: 0.4, source: "measured: seeds 0-59 settle at 0.339-0.344 s"}
  late_max_abs.x1: {lt: 0.001, source: "measured: seeds 0-59, 0.00032-0.00061 rad"}
  max_abs_u: {lt: 2.6, source: "measured: seeds 0-59, 2.397 N m"}
