//! The `ir` pass (placeholder until its issue lands).
