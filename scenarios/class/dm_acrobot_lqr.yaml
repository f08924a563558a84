# dm_control's own acrobot (suite/acrobot.xml from the installed dm-control, loaded unmodified):
# two 1 m capsule links of 1 kg (inertia from the capsules), hinge damping 0.05, the elbow
# driven through gear 2 with ctrlrange +-1, so u is the motor's control in [-1, 1] (2 N m at
# most); the model declares no coordinate map, so the default applies: x1 = shoulder, x3 =
# elbow (the joints in qpos order; the elbow angle relative to the upper arm).
# Gains: pole placement on MuJoCo's linearization (`hsmc-mj linearize`), sliding poles
# (-6, -4, -2); with slower poles (-3, -2, -1) and (-2, -1.5, -1) the elbow never settles within
# 6 s (seed 0; the shoulder at 3.3 and 4.0 s), faster ones ask for more than the motor gives.
# The motor is weak: from 0.02 rad the upright is lost by HSMC and LQR alike (seed 0), so the
# start is 0.01 rad.
# Disturbance: eq. (39)'s form (an offset plus a uniform part, offset/bound as the paper's
# 0.0872/0.5872), with the bound 0.1% of |b_i(0)| u_max = (7.88, 25.07) x 1: at 0.5% it already
# topples the plant on most seeds (seeds 0 and 7 at 1.39 and 1.49 s).
name: dm_acrobot_lqr
description: dm_control's acrobot (unmodified), LQR on MuJoCo's linearization, from 0.01 rad
plant: {model: "dm_control:suite/acrobot.xml"}
initial_state: [0.01, 0, 0, 0]
timing: {duration: 6}
controller: {type: lqr, Q: [10, 1, 10, 1], R: 1}
disturbance:
  terms:
    - {type: paper_eq39, offset: [0.0012, 0.0038], amplitude: [0.0067, 0.0213]}
expect:
  over: {seeds: 20}
  status: {eq: completed, source: "measured: seeds 0-59, every run completes"}
  max_abs_u: {le: 1, source: "limit: the motor's ctrlrange, +-1 (u is what the actuator applied)"}
  settle_time.x1: {lt: 2, source: "measured: seeds 1000-1059 settle at 1.21-1.28 s"}
  # the disturbance's offset leaves the elbow off its band (it settles on 19 of 60 seeds only)
  late_max_abs.x3: {lt: 0.035, source: "measured: seeds 1000-1059, 0.021-0.027 rad"}
