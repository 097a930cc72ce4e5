//! The errors of the language server: a request about a document that is not open, bad
//! parameters from the client, and a transport that failed.

use miette::Diagnostic;
use thiserror::Error;

/// Why a request, a notification or the server failed.
#[derive(Debug, Error, Diagnostic)]
pub enum LspError {
    /// A `textDocument/hover` (or an edit, or a close) for a URI never opened, or closed.
    #[error("document `{uri}` is not open")]
    #[diagnostic(
        code(stlc::lsp::not_open),
        help("the client must send `textDocument/didOpen` first")
    )]
    NotOpen {
        /// The URI as the client sent it.
        uri: String,
    },

    /// `{"method": "textDocument/hover", "params": 3}`.
    #[error("invalid parameters for `{method}`")]
    #[diagnostic(code(stlc::lsp::invalid_params))]
    Params {
        /// The request's or notification's method.
        method: String,
        /// What the decoder found.
        #[source]
        source: serde_json::Error,
    },

    /// The client broke the protocol (no `initialize` first, a malformed message).
    #[error("protocol error")]
    #[diagnostic(code(stlc::lsp::protocol))]
    Protocol(#[from] lsp_server::ProtocolError),

    /// The client's end of the connection closed while the server was sending.
    #[error("the connection to the client closed")]
    #[diagnostic(code(stlc::lsp::disconnected))]
    Disconnected,

    /// Reading standard input or writing standard output failed.
    #[error("cannot use standard input and output")]
    #[diagnostic(code(stlc::lsp::io))]
    Io(#[from] std::io::Error),

    /// The server's capabilities or a response could not be encoded.
    #[error("cannot encode a message")]
    #[diagnostic(code(stlc::lsp::encode))]
    Encode(#[source] serde_json::Error),
}
