# the built-in LQR scenario with the plug-in LQR of lqr_plugin.py in its place
extends: ../../../scenarios/realism/lqr_small.yaml
name: lqr_plugin
controller:
  type: python
  target: lqr_plugin.py:PluginLQR
  params: {Q: [100, 1, 100, 1, 10, 1], R: 0.01}
timing:
  duration: 3
