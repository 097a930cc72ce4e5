//! The language server: the document engine driven in process (every request, with insta
//! snapshots of its responses), random edit sequences, and the transport over an in-memory
//! connection.

mod assist;
mod edit;
mod engine;
mod robust;
mod server;
mod support;
