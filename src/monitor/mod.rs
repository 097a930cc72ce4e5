//! The `monitor` pass (placeholder until its issue lands).
