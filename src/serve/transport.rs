//! The boundary between the loop and the plant: a [`Transport`] reads nodes into
//! [`Reading`]s and writes [`Value`]s to nodes, by node id. The loop knows nothing of OPC UA;
//! the OPC UA client (feature `opcua`) is one implementation, the tests' fake plant another.

/// A value read from a node, with its status.
#[derive(Clone, Debug, PartialEq)]
pub struct Reading {
    /// The node's value: one number for a scalar, one per element for an array (a forecast).
    pub values: Vec<f64>,
    /// Whether the server marked the value good.
    pub quality: Quality,
}

/// The status of a read value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quality {
    /// A good value.
    Good,
    /// A bad or uncertain value, with the server's status code (OPC UA: the 32-bit
    /// `StatusCode`).
    Bad {
        /// The status code.
        code: u32,
    },
}

impl Reading {
    /// A good scalar reading.
    pub fn good(value: f64) -> Self {
        Reading {
            values: vec![value],
            quality: Quality::Good,
        }
    }
}

/// A value to write to a node.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// A double (inputs, robustness).
    Double(f64),
    /// A string (status, fault).
    Text(String),
    /// A boolean (verdicts).
    Bool(bool),
}

/// The outcome of one node's write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WriteStatus {
    /// The server took the value.
    Accepted,
    /// The server refused it, with its status code.
    Refused {
        /// The status code.
        code: u32,
    },
}

/// A failure of the connection itself (not of one node): the loop reconnects with backoff.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct TransportError {
    /// What failed, lowercase.
    pub message: String,
}

impl TransportError {
    /// An error saying `message`.
    pub fn new(message: impl Into<String>) -> Self {
        TransportError {
            message: message.into(),
        }
    }
}

/// The plant's side of the loop: a session that reads and writes nodes by id, blocking for
/// at most the transport's request timeout.
pub trait Transport {
    /// Opens (or reopens) the session.
    fn connect(&mut self) -> Result<(), TransportError>;

    /// Whether the session is open as far as the transport knows.
    fn is_connected(&self) -> bool;

    /// Reads `nodes`, one reading per node in order. A node that cannot be read is a bad
    /// reading; an error is a lost connection.
    fn read(&mut self, nodes: &[&str]) -> Result<Vec<Reading>, TransportError>;

    /// Writes `values` to their nodes, one status per write in order. A refused node is a
    /// status; an error is a lost connection.
    fn write(&mut self, values: &[(&str, Value)]) -> Result<Vec<WriteStatus>, TransportError>;

    /// Closes the session (at the end of a run).
    fn disconnect(&mut self);
}
