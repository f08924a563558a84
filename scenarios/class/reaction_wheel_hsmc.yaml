# reaction_wheel: HSMC with pole-placement gains, from a tilt, under an eq. (39)-type disturbance.
# Gains: `poles:` are the sliding-mode poles; Ackermann's formula places the surface C on MuJoCo's
# linearization at the origin and c_r = C_(2i-1)/C_(2i), lambda from the C_(2i) ratios
# (hsmc_mj.controllers.hsmc.gains_from_surface): c = (7.179, 3.243), lambda = 48.07.
# Why these poles: a real set beyond the plant's unstable pole (7.2 rad/s); the surface also
# brings the wheel's angle back, slowly (it spins to 9 rad first).
# The LQR baseline on the same plant, start and disturbance: reaction_wheel_lqr.yaml.
name: reaction_wheel_hsmc
description: reaction_wheel, HSMC from poles [-8, -10, -12], eq. (39)-type disturbance
plant: {model: ../../models/reaction_wheel.xml}
initial_state: [pi/30, 0, 0, 0]   # the pendulum 6 degrees from upright, the wheel at rest
timing: {duration: 4}
# x3 is a rotor angle (hsmc:kinds in the model: rotor): it turns freely, no divergence limit
controller:
  type: hsmc
  ordering: [pendulum, wheel]
  poles: [-8, -10, -12]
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
  settle_time.x1: {lt: 0.52, source: "measured: seeds 0-59 settle at 0.449-0.451 s"}
  late_max_abs.x1: {lt: 0.003, source: "measured: seeds 0-59, 0.0015-0.0020 rad"}
  max_abs.x3:
    lt: 10
    source: "measured: seeds 0-59, 9.16-9.20 rad (the wheel spins 1.5 turns and comes back)"
  max_abs_u: {lt: 0.75, source: "measured: seeds 0-59, 0.6725 N m"}
