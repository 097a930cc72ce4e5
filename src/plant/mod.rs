//! The `plant` pass (placeholder until its issue lands).
