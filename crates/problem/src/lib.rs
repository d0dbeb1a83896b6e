//! Calibration problems: robots, unknowns, datasets, the Constraint and Solver traits, reports, the plugin registry
