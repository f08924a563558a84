# pendubot: HSMC with pole-placement gains, from a tilt, under an eq. (39)-type disturbance.
# Gains: `poles:` are the sliding-mode poles; Ackermann's formula places the surface C on MuJoCo's
# linearization at the origin and c_r = C_(2i-1)/C_(2i), lambda from the C_(2i) ratios
# (hsmc_mj.controllers.hsmc.gains_from_surface): c = (1.846, 6.766), lambda = 0.9686.
# Why these poles: a real set near the plant's unstable poles (10.6, 4.7); from the 6 degree
# start it keeps the torque at a fifth of the motor's 6 N m limit (the model's ctrlrange, never
# reached), the least of the sets tried: (-2, -3, -4) settles x1 at 3.65-3.71 s with 2.25 N m,
# (-8, -10, -12) at 1.61-1.62 s with 1.98 N m (seeds 0-19; measured 2026-12-24).
# The LQR baseline on the same plant, start and disturbance: pendubot_lqr.yaml.
name: pendubot_hsmc
description: pendubot, HSMC from poles [-4, -6, -8], eq. (39)-type disturbance
plant: {model: ../../models/pendubot.xml}
initial_state: [pi/30, 0, pi/30, 0]   # 6 degrees, both links in line
timing: {duration: 4}
controller:
  type: hsmc
  ordering: [link1, link2]
  poles: [-4, -6, -8]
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
  settle_time.x1: {lt: 2.4, source: "measured: seeds 0-59 settle at 2.015-2.048 s"}
  late_max_abs.x1: {lt: 0.03, source: "measured: seeds 0-59, 0.021-0.024 rad"}
  max_abs_u: {lt: 1.6, source: "measured: seeds 0-59, 1.330-1.337 N m (the motor's limit is 6 N m)"}
