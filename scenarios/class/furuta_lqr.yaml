# furuta: the LQR baseline (u = -K x on MuJoCo's linearization at the origin), on the same plant,
# start and disturbance as furuta_hsmc.yaml. Q weights the angles (and the cart/ball position)
# over the rates; R was raised until the 1 ms loop holds the gain.
name: furuta_lqr
description: furuta, LQR baseline, eq. (39)-type disturbance
plant: {model: ../../models/furuta.xml}
initial_state: [pi/30, 0, 0, 0]   # the pendulum 6 degrees from upright, the arm at 0
timing: {duration: 4}
# x3 is a rotor angle (hsmc:kinds in the model: rotor): it turns freely, no divergence limit
controller:
  type: lqr
  Q: [100, 1, 10, 1]
  R: 100
disturbance:
  # eq. (39)-type, scaled to this plant: d = sigma (0.0872 + 0.5 rho) on the unactuated
  # coordinate's acceleration and sigma 0.5 rho on the actuated one (arm), as the
  # paper's d1, d2 and d3; rho ~ U[-1, 1]. sigma = 0.596 makes the bound sigma 0.5872 2% of
  # max_i |f_i| at the start, 17.5 (x2'') (the paper's 0.5872 is 0.46% of its |f1| = 127 at pi/6).
  terms:
    - {type: paper_eq39, offset: [0.052, 0], amplitude: [0.298, 0.298]}
expect:
  over: {seeds: 20}
  status: {eq: completed, source: "measured: seeds 0-59, every run completed (docs/class.md)"}
  settle_time.x1: {lt: 0.35, source: "measured: seeds 0-59 settle at 0.302 s"}
  settle_time.x3: {lt: 1.2, source: "measured: seeds 0-59, 0.937-0.938 s (arm within 0.05 rad)"}
  max_abs.x3: {lt: 0.3, source: "measured: seeds 0-59, 0.259 rad"}
  max_abs_u: {lt: 0.5, source: "measured: seeds 0-59, 0.430 N m"}
