# A plug-in controller with a compiled law (state_feedback.py beside this file;
# docs/plugins.md, "Compiled laws"): the LQR of scenarios/realism/lqr_small.yaml written as a
# plug-in. With the compiled engine asked for, `hsmc-mj run` prints "engine: compiled (numba)"
# for it (under the default engine auto its 10 000 steps are a short run: the Python engine):
#   HSMC_MJ_ENGINE=compiled hsmc-mj run examples/compiled_plugin/state_feedback.yaml
extends: ../../scenarios/realism/lqr_small.yaml
name: state_feedback_plugin
description: u = -K x (the LQR gain of lqr_small.yaml), a plug-in with a compiled law
controller:
  type: python
  target: state_feedback.py:StateFeedback
  params: {Q: [100, 1, 100, 1, 10, 1], R: 0.01}
