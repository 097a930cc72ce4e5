//! Printers (placeholder).
