# n = 4: a cart with three thin rods (models/cart_triple_pendulum.xml), HSMC from
# (pi/9, 0, pi/18, 0, pi/36, 0, 0, 0). Gains from the pole-placement surface with sliding poles
# (-13, -11, -9, -7, -5 +- 5j, -1): c = (105.05, 36.948, 19.729, 0.6166),
# lambdas = (-0.1179, -0.7565, 4.3084).
name: cart_triple_pendulum_hsmc
description: n = 4 cart triple pendulum, HSMC with pole-placement gains
plant: {model: ../models/cart_triple_pendulum.xml}
initial_state: [pi/9, 0, pi/18, 0, pi/36, 0, 0, 0]
controller:
  type: hsmc
  ordering: [lower, middle, upper, cart]
  poles: [-13, -11, -9, -7, -5+5j, -5-5j, -1]
disturbance:
  terms:
    - {type: paper_eq39, offset: [0.0872, 0.0872, 0.0872, 0], amplitude: [0.5, 0.5, 0.5, 0.5]}
expect:
  status: {eq: completed, source: "measured: seeds 0-59, every run completes"}
  settle_time.x1: {lt: 5, source: "measured: seeds 0-59 settle at 0.960-1.032 s"}
  settle_time.x5: {lt: 5, source: "measured: seeds 0-59 settle at 0.985-1.056 s"}
  final_abs.x1: {lt: 0.02, source: "measured: seeds 0-59 end 0.000038-0.0088 rad off (the 0.02 rad angle band)"}
  final_abs.x7: {lt: 0.1, source: "measured: seeds 0-59 end 0.027-0.055 m off"}
