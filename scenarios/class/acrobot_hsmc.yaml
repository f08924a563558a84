# acrobot: HSMC with pole-placement gains, from a tilt, under an eq. (39)-type disturbance.
# Gains: `poles:` are the sliding-mode poles; Ackermann's formula places the surface C on MuJoCo's
# linearization at the origin and c_r = C_(2i-1)/C_(2i), lambda from the C_(2i) ratios
# (hsmc_mj.controllers.hsmc.gains_from_surface): c = (2.5, 2.049), lambda = 1.071.
# Why these poles: for the acrobot every stable placement nearly cancels the denominator of
# eq. (17), sum_r w_r b_r (3.4% of sum_r |w_r b_r| for these poles, less for faster ones, 13% for
# the slowest set tried, (-0.5, -1, -1.5)), so the law is fragile where b(x) drifts from
# b(0): (-2, -3, -4) is a moderate real set, not the best one: (-3, -4, -5) settles x1 sooner
# (1.89-1.91 s, seeds 0-19) for about the same torque (9.5-9.6 N m; measured 2026-12-24), and
# from 0.1 rad the sets tried that settle need 65-200 N m. Link 2 swings ~12 times the initial
# tilt (35 degrees) to recover 3.
# The LQR baseline on the same plant, start and disturbance: acrobot_lqr.yaml.
name: acrobot_hsmc
description: acrobot, HSMC from poles [-2, -3, -4], eq. (39)-type disturbance
plant: {model: ../../models/acrobot.xml}
initial_state: [pi/60, 0, pi/60, 0]   # 3 degrees, both links in line (x1 = x3 = pi/60)
timing: {duration: 4}
controller:
  type: hsmc
  ordering: [link1, link2]
  poles: [-2, -3, -4]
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
  settle_time.x1: {lt: 3.0, source: "measured: seeds 0-59 settle at 2.588-2.643 s"}
  max_abs.x3: {lt: 0.7, source: "measured: seeds 0-59, 0.600-0.603 rad (link 2 swings to 35 degrees)"}
  late_max_abs.x1: {lt: 0.1, source: "measured: seeds 0-59, 0.078-0.081 rad (still converging at 2-4 s)"}
  max_abs_u: {lt: 10, source: "measured: seeds 0-59, 8.83-8.90 N m"}
