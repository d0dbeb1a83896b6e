//! The lm solver (in progress).
