# a controller kind from an installed package (site/: my_smc with its entry point)
name: my_smc
initial_state: [pi/18, 0, pi/36, 0, 0, 0]
timing: {duration: 3}
controller:
  type: my_smc
  params: {surface: [-2.2296, -0.0121, 3.1639, 0.1982, 0.2026, 0.2813], k: 2.0, phi: 0.05}
expect:
  status: completed
  final_abs.x1: {lt: 0.05}
