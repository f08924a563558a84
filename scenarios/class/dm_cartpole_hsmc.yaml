# dm_control's own cart-pole (suite/cartpole.xml from the installed dm-control, loaded
# unmodified): a 1 kg cart on a rail limited to +-1.8 m, a 1 m capsule pole of 0.1 kg, small
# joint damping, the cart driven through gear 10 with ctrlrange +-1, so u is the motor's control
# in [-1, 1] (10 N at most). No coordinate map in the model, so the default applies: x1 = slider
# (the cart), x3 = hinge_1 (the pole, 0 upright), the joints in qpos order.
# Gains: pole placement on MuJoCo's linearization (`hsmc-mj linearize`), sliding poles
# (-6, -3, -1.5): (-4, -2, -1) settles the cart only after 5 s, (-8, -4, -2) saturates longer.
# Disturbance: eq. (39)'s form (an offset plus a uniform part, offset/bound as the paper's
# 0.0872/0.5872) with the bound 1% of |b_i(0)| u_max = (9.73, 14.14) x 1.
name: dm_cartpole_hsmc
description: dm_control's cart-pole (unmodified), HSMC from pole placement, from a 0.2 rad tilt
plant: {model: "dm_control:suite/cartpole.xml"}
initial_state: [0, 0, 0.2, 0]
timing: {duration: 8}
controller:
  type: hsmc
  ordering: [hinge_1, slider]
  poles: [-6, -3, -1.5]
disturbance:
  terms:
    - {type: paper_eq39, offset: [0.0146, 0.0212], amplitude: [0.0827, 0.1202]}
expect:
  over: {seeds: 20}
  status: {eq: completed, source: "measured: seeds 0-59, every run completes"}
  max_abs_u: {le: 1, source: "limit: the motor's ctrlrange, +-1 (u is what the actuator applied)"}
  settle_time.x3: {lt: 2, source: "measured: seeds 1000-1059 (--set seed=S), the pole settles at 1.39-1.42 s"}
  settle_time.x1: {lt: 3.5, source: "measured: seeds 1000-1059, the cart settles at 2.86-2.95 s"}
  late_max_abs.x1: {lt: 0.035, source: "measured: seeds 1000-1059, the cart's late wander 0.019-0.024 m"}
