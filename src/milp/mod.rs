//! The `milp` pass (placeholder until its issue lands).
