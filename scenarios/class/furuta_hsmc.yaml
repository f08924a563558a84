# furuta: HSMC with pole-placement gains, from a tilt, under an eq. (39)-type disturbance.
# Gains: `poles:` are the sliding-mode poles; Ackermann's formula places the surface C on MuJoCo's
# linearization at the origin and c_r = C_(2i-1)/C_(2i), lambda from the C_(2i) ratios
# (hsmc_mj.controllers.hsmc.gains_from_surface): c = (12.71, 2.93), lambda = -1.364.
# Why these poles: a real set around the plant's unstable pole (10.0 rad/s); slower sets (-4, -6,
# -8) also hold but swing the arm further (0.79 rad, seed 0).
# The LQR baseline on the same plant, start and disturbance: furuta_lqr.yaml.
name: furuta_hsmc
description: furuta, HSMC from poles [-8, -10, -12], eq. (39)-type disturbance
plant: {model: ../../models/furuta.xml}
initial_state: [pi/30, 0, 0, 0]   # the pendulum 6 degrees from upright, the arm at 0
timing: {duration: 4}
# x3 is a rotor angle (hsmc:kinds in the model: rotor): it turns freely, no divergence limit
controller:
  type: hsmc
  ordering: [pendulum, arm]
  poles: [-8, -10, -12]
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
  settle_time.x1: {lt: 0.55, source: "measured: seeds 0-59 settle at 0.476-0.477 s"}
  settle_time.x3:
    lt: 1.6
    source: "measured: seeds 0-59, 1.211-1.215 s (arm within the rotor band, 0.05 rad)"
  max_abs.x3: {lt: 0.5, source: "measured: seeds 0-59, 0.435 rad"}
  max_abs_u: {lt: 0.02, source: "measured: seeds 0-59, 0.0175 N m"}
