//! Simulation support: true systems from nominal values and perturbations, seeded noise, reachability
