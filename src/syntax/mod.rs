//! The `syntax` pass (placeholder until its issue lands).
