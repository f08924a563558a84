# Gain search for the paper's controller (it picked its gains "by trial and error"):
# minimize ISE of the angles and the cart plus a force penalty over c, lambda, k, eta, subject
# to no divergence and |u| <= 400 N, from the paper's start and from a larger one, each with one
# fixed disturbance seed for the whole search (common random numbers).
#   hsmc-mj tune studies/tune_paper.yaml
name: tune_paper
description: "HSMC gains: ISE + force penalty, no divergence, |u| <= 400 N"
type: tune
base: ../scenarios/paper_fig3.yaml
seed: 2009
set:
  timing.duration: 5
  expect: {}
tune:
  parameters:
    # a box around the paper's gains (184.26, 15.96, 0.72; -0.06, 0.45; 1.5; 0.02): most of a
    # wider box diverges, which leaves the optimizer nothing to rank
    controller.c.0: [100, 300]
    controller.c.1: [8, 30]
    controller.c.2: [0.3, 1.5]
    controller.lambdas.0: [-0.3, 0.2]
    controller.lambdas.1: [0.2, 1.0]
    controller.k: [0.5, 5]
    controller.eta: [0, 0.5]
  cases:
    paper_start: {}
    larger_start: {initial_state: [pi/4.5, 0, pi/6, 0, 0, 0]}   # (40, 30) degrees
  cost:
    terms: {ise.angles: 1.0, ise.cart: 1.0, max_abs_u: 1.0e-3}
    force_bound: 400
  optimizer:
    method: differential_evolution
    maxiter: 20
    popsize: 4
