# n = 2: a cart with one thin rod (models/cart_pendulum.xml), HSMC from a 45 degree tilt.
# Gains from pole placement: the surface C with sliding poles (-10, -5 +- 5j) on MuJoCo's
# linearization gives c_r = C_{2i-1}/C_{2i} and lambda_1 = C_2/C_4 (hsmc_mj.controllers.hsmc.
# gains_from_surface): c = (11.5867, 3.3333), lambda = 0.1321.
name: cart_pendulum_hsmc
description: n = 2 cart pendulum, HSMC with pole-placement gains, from (pi/4, 0, 0, 0)
plant: {model: ../models/cart_pendulum.xml}
initial_state: [pi/4, 0, 0, 0]
controller:
  type: hsmc
  ordering: [pendulum, cart]
  poles: [-10, -5+5j, -5-5j]
disturbance:
  terms:
    - {type: paper_eq39, offset: [0.0872, 0], amplitude: [0.5, 0.5]}
expect:
  status: {eq: completed, source: "measured: seeds 0-59, every run completes"}
  settle_time.x1: {lt: 3, source: "measured: seeds 0-59 settle at 1.420-1.517 s"}
  final_abs.x1: {lt: 0.02, source: "measured: seeds 0-59 end 0.000077-0.0074 rad off (the 0.02 rad angle band)"}
  final_abs.x3: {lt: 0.05, source: "measured: seeds 0-59 end 0.000017-0.0015 m off (the 0.05 m position band)"}
