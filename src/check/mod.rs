//! The `check` pass (placeholder until its issue lands).
