//! Jacobians of the flange pose with respect to the joints and to the kinematic parameters.
//! (Implementation pending: see the crate docs for the convention.)
