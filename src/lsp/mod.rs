//! The language server (`stlc lsp`): LSP messages over stdio in, diagnostics and answers out.
//!
//! Two layers, as in ruff's server: [`Engine`] holds the open documents and answers each
//! request from their text with the library's own passes (the checker of `stlc check`, the
//! formatter of `stlc fmt`), and [`server`] is the transport (`lsp-server`, rust-analyzer's
//! message loop) that decodes messages, calls the engine and sends its answers. Tests drive
//! the engine without a transport.

mod complete;
mod config;
mod diagnostics;
mod engine;
mod error;
mod format;
mod navigate;
mod position;
mod rename;
pub mod server;
mod tokens;

pub use config::SettingsError;
pub use engine::Engine;
pub use error::{LspError, RenameRefusal};
pub use server::{serve, serve_stdio};
