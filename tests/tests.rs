//! armcal's integration tests: one binary (ripgrep's layout), one module per concern.

mod bad_input;
mod common;
mod consistency;
mod custom_constraint;
mod degeneracy;
mod errata;
mod eye_to_hand;
mod jacobians;
mod lm;
mod multi_arm;
mod noise_scaling;
mod outliers;
mod pose_noise_scaling;
mod real_data;
mod reference;
mod simulation;
mod urdf;
mod verdict;
