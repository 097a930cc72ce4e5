//! The `koopman` pass (placeholder until its issue lands).
