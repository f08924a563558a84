# tora: HSMC with pole-placement gains, from a tilt, under an eq. (39)-type disturbance.
# Gains: `poles:` are the sliding-mode poles; Ackermann's formula places the surface C on MuJoCo's
# linearization at the origin and c_r = C_(2i-1)/C_(2i), lambda from the C_(2i) ratios
# (hsmc_mj.controllers.hsmc.gains_from_surface): c = (142.1, 1.937), lambda = -3.831.
# Why these poles: the cart is an undamped oscillator at 11.5 rad/s that the rotor reaches only
# through the coupling eps = 0.2. Real sets, or complex pairs away from that frequency, give a
# negative slope c_cart (refused: eq. (3) needs c_i > 0) or diverge within 0.1 s; a lightly
# damped pair at the oscillator's frequency plus a slow real pole works, slowly.
# The LQR baseline on the same plant, start and disturbance: tora_lqr.yaml.
name: tora_hsmc
description: tora, HSMC from poles [-2, -1+11j, -1-11j], eq. (39)-type disturbance
plant: {model: ../../models/tora.xml}
initial_state: [0.025, 0, 0, 0]   # the cart 25 mm from rest, the rotor at rest
timing: {duration: 6}
# x3 is a rotor angle (hsmc:kinds in the model: rotor): it turns freely, no divergence limit
metrics: {tolerance: {x1: 0.002}}   # settling band of the position [m]
controller:
  type: hsmc
  ordering: [cart, rotor]
  poles: [-2, -1+11j, -1-11j]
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
  late_max_abs.x1:
    lt: 0.013
    source: "measured: seeds 0-59, 0.0076-0.0102 m (settles to 2 mm at 4.5-5.9 s)"
  max_abs.x1:
    lt: 0.052
    source: "measured: seeds 0-59, 0.0426-0.0472 m (the cart first swings wider than its start)"
  max_abs.x3:
    lt: 4.6
    source: "measured: seeds 0-59, 3.96-4.13 rad (the rotor turns ~2/3 of a revolution)"
  max_abs_u: {lt: 0.17, source: "measured: seeds 0-59, 0.137-0.150 N m"}
