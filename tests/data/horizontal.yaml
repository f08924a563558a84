# A cart pendulum started with its rod horizontal: the cart's force has no moment about the hinge
# there (b_pendulum = 0 at x1 = pi/2), so the HSMC law is undefined at the initial state. b is
# non-zero at the origin, so the scenario is valid input; the run fails (exit 1) at t = 0.
name: horizontal
plant: {model: cart_pendulum.xml}
initial_state: [pi/2, 0, 0, 0]
controller: {type: hsmc, c: [10, 1], lambdas: [0.5]}
disturbance: {enabled: false}
limits: {angle: 2}
timing: {duration: 1}
