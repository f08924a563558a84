# Monte Carlo robustness of the paper's run (Fig. 3): disturbance seeds and +-10% masses.
# Every run draws its own eq. (39) disturbance (its seed derives from the study seed and its
# index) and scales the cart's and both rods' masses (and inertias) by factors from a scrambled
# Sobol design in [0.9, 1.1]: the plant MuJoCo steps differs from the nominal model the
# controller uses. The three controllers (the HSMC with and without the compensator, and the
# super-twisting plug-in of examples/super_twisting) see the same 256 mass draws; their
# disturbance seeds differ (a run's seed follows its index), so they compare as distributions.
# 768 runs of 10 s, all on compiled workers (the plug-in offers its compiled law); the
# perturbed plant is rebuilt per run.
#   hsmc-mj sweep studies/monte_carlo_paper.yaml
name: monte_carlo_paper
description: "HSMC with and without the compensator, and a super-twisting plug-in: 256 plants with +-10% masses, eq. (39) disturbances"
base: ../scenarios/paper_fig3.yaml
seed: 2009
set:
  expect: {}
success:                      # the paper's claims for Fig. 3
  status: completed
  settle_time.x1: {lt: 4}
  settle_time.x3: {lt: 4}
  final_abs.x1: {lt: 0.02}
  final_abs.x3: {lt: 0.02}
  final_abs.x5: {lt: 0.02}
samples: 256
axes:
  - name: controller
    variants:
      hsmc_compensator: {}
      hsmc_no_compensator: {controller.compensator: none}
      super_twisting:         # a plug-in (examples/super_twisting): the HSMC's surfaces, a continuous reaching law
        controller:
          type: python
          target: ../examples/super_twisting/super_twisting.py:SuperTwistingHSMC
          params: {c: [184.26, 15.96, 0.72], lambdas: [-0.06, 0.45], k: 1.5, alpha: 2.0, beta: 2.0}
  - {key: plant.perturb.mass.cart, sobol: {low: 0.9, high: 1.1}}
  - {key: plant.perturb.mass.lower_rod, sobol: {low: 0.9, high: 1.1}}
  - {key: plant.perturb.mass.upper_rod, sobol: {low: 0.9, high: 1.1}}
