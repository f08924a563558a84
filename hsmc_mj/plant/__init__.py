"""the plant and its dynamics: the MJCF model, paper coordinates, f and b, perturbed copies."""
