//! The errors of `stlc serve`: a config that cannot be read or is rejected, a controller that
//! cannot be built over it, a transport that cannot start, a trace that cannot be written.
//!
//! A fault of the plant's signals (stale, bad status, out of range, a lost connection) or a
//! refused write is *not* an error: the loop applies the safe input, records the fault in the
//! trace and on the status node, and keeps going ([`super::Fault`]).

use miette::Diagnostic;
use thiserror::Error;

/// Everything that stops `stlc serve` from starting or from writing its trace.
#[derive(Debug, Error, Diagnostic)]
pub enum ServeError {
    /// The config file cannot be read.
    #[error("cannot read the serve config `{path}`")]
    #[diagnostic(code(stlc::serve::read))]
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },

    /// The config is not valid TOML, or a key has the wrong type or is unknown.
    #[error("invalid serve config `{path}`: {message}")]
    #[diagnostic(
        code(stlc::serve::parse),
        help("docs/deploy.md lists every key of the serve config")
    )]
    Parse {
        /// The file.
        path: String,
        /// The parser's message (it names the key and line).
        message: String,
    },

    /// A key whose value is outside its domain.
    #[error("invalid value of `{key}` in `{path}`: {reason}")]
    #[diagnostic(code(stlc::serve::invalid))]
    Invalid {
        /// The file.
        path: String,
        /// The key, dotted (`measure.t1.range`).
        key: String,
        /// What is required, lowercase.
        reason: String,
    },

    /// A signal of the controller that the config does not map to a node.
    #[error("the {role} `{name}` of the controller has no node in `{path}`")]
    #[diagnostic(
        code(stlc::serve::unmapped),
        help("add `[{table}.{name}]` with its `node`")
    )]
    Unmapped {
        /// The file.
        path: String,
        /// `state`, `input` or `disturbance`.
        role: &'static str,
        /// The table it belongs in (`measure`, `input`, `disturbance`).
        table: &'static str,
        /// The signal.
        name: String,
    },

    /// A signal of the config that the controller does not have.
    #[error("`{table}.{name}` in `{path}` is not a {role} of the controller")]
    #[diagnostic(code(stlc::serve::unknown_signal), help("{help}"))]
    UnknownSignal {
        /// The file.
        path: String,
        /// The table (`measure`, `input`, `disturbance`).
        table: &'static str,
        /// `state`, `input` or `disturbance`.
        role: &'static str,
        /// The signal.
        name: String,
        /// The names it could be.
        help: String,
    },

    /// Security mode `None` without `--insecure`.
    #[error("security mode `None` in `{path}` needs the `--insecure` flag")]
    #[diagnostic(
        code(stlc::serve::insecure),
        help(
            "use `mode = \"SignAndEncrypt\"` with a certificate, or pass `--insecure` to accept an unencrypted, unauthenticated session"
        )
    )]
    Insecure {
        /// The file.
        path: String,
    },

    /// A secret that cannot be read (its file or environment variable).
    #[error("cannot read the secret `{key}` from {from}")]
    #[diagnostic(
        code(stlc::serve::secret),
        help(
            "secrets come from a file (`password_file`) or an environment variable (`password_env`), never from the command line"
        )
    )]
    Secret {
        /// The config key.
        key: &'static str,
        /// Where it was looked for (a file, or an environment variable), without its value.
        from: String,
    },

    /// The controller cannot be built, or a plan failed for a reason other than the plant.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Mpc {
        /// The controller's error.
        #[from]
        source: crate::MpcError,
    },

    /// The transport cannot be set up (a node id that does not parse, a certificate that
    /// cannot be read, a runtime that cannot start).
    #[error("cannot start the transport: {message}")]
    #[diagnostic(code(stlc::serve::transport))]
    Transport {
        /// What failed, lowercase.
        message: String,
    },

    /// The listener for SIGINT and SIGTERM cannot be set up (`stlc serve` would not stop
    /// cleanly, so it does not start).
    #[error("cannot listen for stop signals: {message}")]
    #[diagnostic(code(stlc::serve::signals))]
    Signals {
        /// What failed, lowercase.
        message: String,
    },

    /// The trace file cannot be written.
    #[error("cannot write the trace `{path}`")]
    #[diagnostic(code(stlc::serve::trace))]
    Trace {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
}

impl ServeError {
    /// Whether the error is about a file that cannot be read or written (exit code 2), rather
    /// than content that is read and rejected (exit code 1).
    pub fn is_io(&self) -> bool {
        matches!(
            self,
            ServeError::Read { .. } | ServeError::Trace { .. } | ServeError::Secret { .. }
        )
    }
}
