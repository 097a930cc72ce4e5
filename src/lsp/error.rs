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

    /// `textDocument/rename` of `y` to `u` where `u` is declared too, or to `always`.
    #[error("cannot rename to `{new_name}`: {reason}")]
    #[diagnostic(code(stlc::lsp::rename_refused))]
    RenameRefused {
        /// The name the client asked for.
        new_name: String,
        /// Why the rename would change what the file means, or break it.
        reason: RenameRefusal,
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

    /// `initializationOptions` or `workspace/didChangeConfiguration` settings that do not
    /// apply, e.g. `{"stlc": {"end": "20"}}` (no unit).
    #[error("invalid `stlc` settings")]
    #[diagnostic(code(stlc::lsp::settings))]
    Settings(#[from] super::config::SettingsError),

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

/// Why a rename is refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
pub enum RenameRefusal {
    /// The cursor is not on a declared name (a keyword, a number, an unknown name).
    #[error("there is no declared name at this position")]
    NothingHere,
    /// The new name is a keyword of the language.
    #[error("it is a keyword")]
    Keyword,
    /// The new name is not what the grammar reads as one name.
    #[error("it is not a name (a letter or `_`, then letters, digits or `_`)")]
    NotAName,
    /// Another declaration has the new name already (one namespace for all declarations).
    #[error("a declaration of that name exists already")]
    Clash,
}
