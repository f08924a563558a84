# ball_beam: the LQR baseline (u = -K x on MuJoCo's linearization at the origin), on the same plant,
# start and disturbance as ball_beam_hsmc.yaml. Q weights the angles (and the cart/ball position)
# over the rates; R was raised until the 1 ms loop holds the gain.
name: ball_beam_lqr
description: ball_beam, LQR baseline, eq. (39)-type disturbance
plant: {model: ../../models/ball_beam.xml}
initial_state: [0, 0, 0.1, 0]   # the ball 0.1 m from the pivot, the beam level
timing: {duration: 4}
metrics: {tolerance: {x3: 0.01}}   # settling band of the position [m]
limits: {x3: 0.5}                  # the ball is off the 1 m beam past its end (models/ball_beam.xml: half-length 0.5 m)
controller:
  type: lqr
  Q: [100, 1, 100, 1]
  R: 1
disturbance:
  # eq. (39)-type, scaled to this plant: d = sigma (0.0872 + 0.5 rho) on the unactuated
  # coordinate's acceleration and sigma 0.5 rho on the actuated one (beam), as the
  # paper's d1, d2 and d3; rho ~ U[-1, 1]. sigma = 0.0866 makes the bound sigma 0.5872 2% of
  # max_i |f_i| at the start, 2.54 (x2'') (the paper's 0.5872 is 0.46% of its |f1| = 127 at pi/6).
  # One value per paper coordinate, in the order beam (x1), ball (x3): the offset is the ball's.
  terms:
    - {type: paper_eq39, offset: [0, 0.00756], amplitude: [0.0433, 0.0433]}
expect:
  # measured 2026-12-24 with --set seed=S, both engines alike
  over: {seeds: 20}
  status: {eq: completed, source: "measured: seeds 0-59, every run completed (docs/class.md)"}
  settle_time.x3: {lt: 1.3, source: "measured: seeds 0-59 settle at 1.175-1.192 s"}
  late_max_abs.x3:
    lt: 0.003
    source: "measured: seeds 0-59, 0.0017-0.0024 m (Q = [100, 1, 10, 1]: 0.012-0.013 m, seeds 0-19)"
  max_abs.x1: {lt: 0.06, source: "measured: seeds 0-59, 0.0530-0.0534 rad"}
  max_abs_u: {lt: 1.2, source: "measured: seeds 0-59, 1.115 N m"}
