//! The `mpc` pass (placeholder until its issue lands).
