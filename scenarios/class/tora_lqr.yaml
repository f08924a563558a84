# tora: the LQR baseline (u = -K x on MuJoCo's linearization at the origin), on the same plant,
# start and disturbance as tora_hsmc.yaml. Q weights the angles (and the cart/ball position)
# over the rates; R was raised until the 1 ms loop holds the gain.
name: tora_lqr
description: tora, LQR baseline, eq. (39)-type disturbance
plant: {model: ../../models/tora.xml}
initial_state: [0.025, 0, 0, 0]   # the cart 25 mm from rest, the rotor at rest
timing: {duration: 6}
# x3 is a rotor angle (hsmc:kinds in the model: rotor): it turns freely, no divergence limit
metrics: {tolerance: {x1: 0.002}}   # settling band of the position [m]
controller:
  type: lqr
  Q: [100000, 1, 10, 1]
  R: 1
disturbance:
  # eq. (39)-type, scaled to this plant: d = sigma (0.0872 + 0.5 rho) on the unactuated
  # coordinate's acceleration and sigma 0.5 rho on the actuated one (rotor), as the
  # paper's d1, d2 and d3; rho ~ U[-1, 1]. sigma = 1.16 makes the bound sigma 0.5872 2% of
  # max_i |f_i| at the start, 34.2 (the rotor's x4'') (the paper's 0.5872 is 0.46% of its |f1| = 127 at pi/6).
  terms:
    - {type: paper_eq39, offset: [0.101, 0], amplitude: [0.582, 0.582]}
expect:
  over: {seeds: 20}
  status: {eq: completed, source: "measured: seeds 0-59, every run completed (docs/class.md)"}
  late_max_abs.x1: {lt: 0.008, source: "measured: seeds 0-59, 0.0030-0.0062 m"}
  max_abs.x3: {lt: 0.7, source: "measured: seeds 0-59, 0.622-0.632 rad"}
  max_abs_u: {lt: 8, source: "measured: seeds 0-59, 7.621 N m"}
