# ball_beam: HSMC with pole-placement gains, from a tilt, under an eq. (39)-type disturbance.
# Gains: `poles:` are the sliding-mode poles; Ackermann's formula places the surface C on MuJoCo's
# linearization at the origin and c_r = C_(2i-1)/C_(2i), lambda from the C_(2i) ratios
# (hsmc_mj.controllers.hsmc.gains_from_surface): c = (5.804, 1), lambda = 0.4558.
# Why these poles: gentle ones; the beam torque reaches the ball only through the offset coupling
# (b_ball(0) = -0.43 against b_beam(0) = 24), and slow poles keep the beam near 1 degree
# (0.018 rad; (-3, -3+3j, -3-3j) tilts it to 0.026 rad, seed 0).
# The LQR baseline on the same plant, start and disturbance: ball_beam_lqr.yaml.
name: ball_beam_hsmc
description: ball_beam, HSMC from poles [-2, -2+2j, -2-2j], eq. (39)-type disturbance
plant: {model: ../../models/ball_beam.xml}
initial_state: [0, 0, 0.1, 0]   # the ball 0.1 m from the pivot, the beam level
timing: {duration: 4}
metrics: {tolerance: {x3: 0.01}}   # settling band of the position [m]
limits: {x3: 0.5}                  # the ball is off the 1 m beam past its end (models/ball_beam.xml: half-length 0.5 m)
controller:
  type: hsmc
  ordering: [beam, ball]
  poles: [-2, -2+2j, -2-2j]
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
  settle_time.x3:
    lt: 2.3
    source: "measured: seeds 0-59, 2.083-2.145 s (ball within 10 mm); 2.48-2.62 s without the compensator"
  late_max_abs.x3:
    lt: 0.015
    source: "measured: seeds 0-59, 0.0120-0.0132 m; 0.024-0.027 m without the compensator"
  max_abs.x1: {lt: 0.02, source: "measured: seeds 0-59, 0.0178-0.0181 rad (the beam tilts about 1 degree)"}
  max_abs_u: {lt: 0.15, source: "measured: seeds 0-59, 0.1324 N m (at the start, the same on every seed)"}
