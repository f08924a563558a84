# Qian, Liu & Yi (2009), section 4, Figs 3-5 (solid curves): the hierarchical sliding-mode
# controller with the lumped compensator takes the cart-double-pendulum from
# (pi/6, 0, pi/18, 0, 0, 0) to the origin under the mismatched disturbances of eq. (39).
# Every key below is also the default; they are written out to show the format.
name: paper_fig3
description: HSMC + robust lumped compensator from (pi/6, 0, pi/18, 0, 0, 0), eq. (39) disturbances
seed: 0

plant:
  model: ../models/cart_double_pendulum.xml   # M = 1 kg, m1 = m2 = 1 kg, l1 = l2 = 0.1 m (full length)

timing:
  timestep: 1.0e-3        # physics step [s]; the paper's results hold from 1e-4 to 1e-3
  integrator: rk4
  duration: 10.0          # [s]
  # control_period: 1.0e-3   # default: every physics step (zero-order hold otherwise)

initial_state: [pi/6, 0, pi/18, 0, 0, 0]   # x1..x6: lower angle, rate, upper angle, rate, cart, velocity

controller:
  type: hsmc
  ordering: [lower, upper, cart]          # S1 = s_lower, S2 = a1 S1 + s_upper, S3 = a2 S2 + s_cart
  c: [184.26, 15.96, 0.72]                # s_i = c_i x_{2i-1} + x_{2i}, eq. (3)
  lambdas: [-0.06, 0.45]                  # the paper's a1, a2, eq. (7)
  k: 1.5
  eta: 0.02
  compensator: robust                     # eq. (18) with sgn(S_n) and |w_r|, what the proof of eq. (24) needs
                                          # (eq. 24 as printed has the signed sum); as_printed | none
  switching: {function: sign}             # or {function: sat, phi: 0.05}

disturbance:
  enabled: true                           # one line turns the disturbances off
  injection: acceleration                 # d_i lands exactly in x2', x4', x6'
  terms:
    - type: paper_eq39                    # d1 = d2 = 0.0872 + 0.5 rho, d3 = 0.5 rho; dbar = (0.5872, 0.5872, 0.5)

limits: {angle: pi/2, position: 10}        # beyond these the run has diverged
metrics:
  # Settling bands. The angles' band is 0.02 rad because after settling the eq. (39)
  # disturbance, white noise redrawn every 1 ms control step, keeps the rods wandering at
  # about 1.2 Hz with an RMS of 0.0037 rad and peaks of 0.006-0.012 rad in x1 (seeds 0..39,
  # t > 4 s; 6e-4 rad with the disturbance off, the same with sat switching: it is the
  # disturbance's response, not chattering). A 0.01 rad band would make "settled" a matter of
  # the seed; 0.02 rad is 5 RMS (docs/scenarios.md: claims over seeds).
  tolerance: {angle: 0.02, position: 0.05, rate: 0.5}

expect:                                    # the paper's claims, checked by `hsmc-mj check`
  # on every one of 20 seeds derived from `seed` (seeds 0..39 measured: settle x1 1.80-2.49 s,
  # x3 1.79-1.86 s, x5 2.75-2.97 s; final |x5| 0.002-0.011 m; ISE cart 0.100-0.112)
  # source: says which thresholds are the paper's and which are this project's measured
  # separators (the paper states no settling time or band: its Figs 3-5 show the curves)
  over: {seeds: 20}
  status: {eq: completed, source: "paper, section 4 and Fig. 3: stabilized from (pi/6, 0, pi/18, 0, 0, 0)"}
  settle_time.x1: {lt: 4, source: "measured: seeds 0-39 settle at 1.80-2.49 s (Fig. 3(a) shows it upright)"}   # both pendulums upright ...
  settle_time.x3: {lt: 4, source: "measured: seeds 0-39 settle at 1.79-1.86 s (Fig. 3(b) shows it upright)"}
  final_abs.x1: {lt: 0.02, source: "measured: the 0.02 rad band (5 RMS of the disturbance's wander, above)"}
  final_abs.x3: {lt: 0.02, source: "measured: the 0.02 rad band (5 RMS of the disturbance's wander, above)"}
  settle_time.x5: {lt: 3.5, source: "measured: seeds 0-39 settle at 2.75-2.97 s (Fig. 3(c): the cart returns)"}   # ... and the cart back at the start of the rail
  final_abs.x5: {lt: 0.02, source: "measured: seeds 0-39 end 0.002-0.011 m off (Fig. 3(c): the cart returns)"}
  ise.cart: {lt: 0.15, source: "measured: seeds 0-39 give 0.100-0.112"}
  max_abs_u: {gt: 200, source: "paper, section 4 and Fig. 4: the force exceeds 200 N at the start"}
