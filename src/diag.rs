//! Diagnostics shared by the passes (placeholder until the front-end issue lands).
