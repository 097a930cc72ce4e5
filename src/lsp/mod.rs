//! The language server (`stlc lsp`): LSP messages over stdio in, diagnostics and answers out.
//!
//! Two layers, as in ruff's server: [`Engine`] holds the open documents and answers each
//! request from their text with the library's own passes (the checker of `stlc check`, the
//! formatter of `stlc fmt`), and [`server`] is the transport (`lsp-server`, rust-analyzer's
//! message loop) that decodes messages, calls the engine and sends its answers. Tests drive
//! the engine without a transport.

mod engine;
mod error;
mod navigate;
mod position;
pub mod server;

pub use engine::Engine;
pub use error::LspError;
pub use server::{serve, serve_stdio};
