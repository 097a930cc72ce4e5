//! The OPC UA [`Transport`] (feature `opcua`): a [`ServeConfig`] → an async-opcua client
//! session on a small tokio runtime of its own, driven from the loop's thread with a timeout
//! on every request. The session's own reconnection is off: the loop reconnects, with its
//! backoff, and records the loss in the trace.

use std::collections::HashMap;
use std::str::FromStr;
use std::sync::Arc;
use std::time::Duration;

use opcua::client::{Client, ClientBuilder, IdentityToken, Session};
use opcua::crypto::SecurityPolicy as UaPolicy;
use opcua::types::{
    AttributeId, DataValue, MessageSecurityMode, NodeId, NumericRange, ReadValueId, StatusCode,
    TimestampsToReturn, UserTokenPolicy, Variant, WriteValue,
};

use super::ServeError;
use super::config::{SecurityMode, SecurityPolicy, ServeConfig};
use super::transport::{Quality, Reading, Transport, TransportError, Value, WriteStatus};

/// The client's application name and URI, as the server sees them.
const APPLICATION_NAME: &str = "stlc serve";
/// See [`APPLICATION_NAME`].
const APPLICATION_URI: &str = "urn:stlc:serve";
/// The session timeout the client asks for, milliseconds: long enough to ride out a short
/// loss of the connection, short enough that a dead client's session is dropped soon.
const SESSION_TIMEOUT_MS: u32 = 60_000;
/// Worker threads of the transport's runtime: the session's event loop (keep-alives) runs
/// on it between cycles.
const RUNTIME_THREADS: usize = 1;
/// The `max_age` of a read, milliseconds: 0 asks the server for the current value.
const READ_MAX_AGE_MS: f64 = 0.0;

/// An OPC UA client session over the nodes of a serve config.
pub struct OpcUaTransport {
    runtime: tokio::runtime::Runtime,
    client: Client,
    endpoint: String,
    policy: UaPolicy,
    mode: MessageSecurityMode,
    identity: IdentityToken,
    timeout: Duration,
    nodes: HashMap<String, NodeId>,
    session: Option<(Arc<Session>, tokio::task::JoinHandle<StatusCode>)>,
}

impl OpcUaTransport {
    /// Builds the client of `config` (its certificate and key, the trusted servers, the user
    /// and password) and parses every node id. Connects only at [`Transport::connect`].
    ///
    /// Errors: a node id that does not parse, a client that cannot be built (PKI), an
    /// unreadable password, a runtime that cannot start.
    pub fn new(config: &ServeConfig) -> Result<OpcUaTransport, ServeError> {
        let transport = |message: String| ServeError::Transport { message };
        let mut nodes = HashMap::new();
        for id in config.node_ids() {
            let parsed = NodeId::from_str(&id)
                .map_err(|_| transport(format!("node id `{id}` does not parse")))?;
            nodes.insert(id, parsed);
        }
        let s = &config.security;
        let (policy, mode) = match (s.policy, s.mode) {
            (SecurityPolicy::None, _) | (_, SecurityMode::None) => {
                (UaPolicy::None, MessageSecurityMode::None)
            }
            (p, m) => (
                match p {
                    SecurityPolicy::Basic256Sha256 => UaPolicy::Basic256Sha256,
                    SecurityPolicy::Aes128Sha256RsaOaep => UaPolicy::Aes128Sha256RsaOaep,
                    SecurityPolicy::Aes256Sha256RsaPss | SecurityPolicy::None => {
                        UaPolicy::Aes256Sha256RsaPss
                    }
                },
                if m == SecurityMode::Sign {
                    MessageSecurityMode::Sign
                } else {
                    MessageSecurityMode::SignAndEncrypt
                },
            ),
        };
        let timeout = Duration::from_secs_f64(config.server.timeout_s);
        let mut builder = ClientBuilder::new()
            .application_name(APPLICATION_NAME)
            .application_uri(APPLICATION_URI)
            .product_uri(APPLICATION_URI)
            .trust_server_certs(s.trust_server_certs)
            .verify_server_certs(!s.trust_server_certs)
            // No reconnection by the session: the loop does it, with its backoff.
            .session_retry_limit(0)
            .request_timeout(timeout)
            .session_timeout(SESSION_TIMEOUT_MS);
        if let Some(dir) = &s.pki_dir {
            builder = builder.pki_dir(dir.clone());
        }
        match (&s.certificate, &s.private_key) {
            (Some(cert), Some(key)) => {
                builder = builder
                    .certificate_path(cert.clone())
                    .private_key_path(key.clone())
                    .create_sample_keypair(false);
            }
            // Without a certificate of its own the client makes a self-signed one in
            // `pki_dir/own/` (the server must then trust it).
            _ => builder = builder.create_sample_keypair(mode != MessageSecurityMode::None),
        }
        let client = builder.client().map_err(|errors| {
            transport(format!(
                "the client config is invalid: {}",
                errors.join("; ")
            ))
        })?;
        let identity = match (&s.user, config.password()?) {
            (Some(user), Some(password)) => IdentityToken::UserName(user.clone(), password.into()),
            _ => IdentityToken::Anonymous,
        };
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(RUNTIME_THREADS)
            .enable_all()
            .build()
            .map_err(|e| transport(format!("cannot start the runtime: {e}")))?;
        Ok(OpcUaTransport {
            runtime,
            client,
            endpoint: config.server.endpoint.clone(),
            policy,
            mode,
            identity,
            timeout,
            nodes,
            session: None,
        })
    }

    fn node(&self, id: &str) -> Result<NodeId, TransportError> {
        self.nodes
            .get(id)
            .cloned()
            .ok_or_else(|| TransportError::new(format!("node `{id}` is not in the config")))
    }

    fn lost(&mut self, message: String) -> TransportError {
        if let Some((_, handle)) = self.session.take() {
            handle.abort();
        }
        TransportError::new(message)
    }
}

/// A read value's numbers: a scalar, or every element of a numeric array.
fn numbers(value: Option<&Variant>) -> Vec<f64> {
    match value {
        Some(Variant::Array(array)) => array.values.iter().filter_map(Variant::as_f64).collect(),
        Some(v) => v.as_f64().into_iter().collect(),
        None => Vec::new(),
    }
}

/// Whether a request's error means the session is gone (the loop reconnects), rather than a
/// fault of the service on a live session (a value is bad, a write refused).
fn is_connection_loss(status: StatusCode) -> bool {
    matches!(
        status,
        StatusCode::BadConnectionClosed
            | StatusCode::BadNotConnected
            | StatusCode::BadCommunicationError
            | StatusCode::BadSecureChannelClosed
            | StatusCode::BadSecureChannelIdInvalid
            | StatusCode::BadSessionClosed
            | StatusCode::BadSessionIdInvalid
            | StatusCode::BadSessionNotActivated
            | StatusCode::BadServerNotConnected
            | StatusCode::BadTcpInternalError
            | StatusCode::BadTimeout
            | StatusCode::BadRequestTimeout
            | StatusCode::BadShutdown
            | StatusCode::BadDisconnect
    )
}

fn data_value(value: &Value) -> DataValue {
    match value {
        Value::Double(v) => DataValue::from(*v),
        Value::Text(t) => DataValue::from(t.as_str()),
        Value::Bool(b) => DataValue::from(*b),
    }
}

impl Transport for OpcUaTransport {
    fn connect(&mut self) -> Result<(), TransportError> {
        if let Some((_, handle)) = self.session.take() {
            handle.abort();
        }
        let user_policy = match &self.identity {
            IdentityToken::UserName(..) => UserTokenPolicy {
                token_type: opcua::types::UserTokenType::UserName,
                ..UserTokenPolicy::anonymous()
            },
            _ => UserTokenPolicy::anonymous(),
        };
        let endpoint: opcua::types::EndpointDescription = (
            self.endpoint.as_str(),
            self.policy.to_uri(),
            self.mode,
            user_policy,
        )
            .into();
        let timeout = self.timeout;
        let identity = self.identity.clone();
        let client = &mut self.client;
        let connected = self.runtime.block_on(async {
            let (session, event_loop) = tokio::time::timeout(
                timeout,
                client.connect_to_matching_endpoint(endpoint, identity),
            )
            .await
            .map_err(|_| "the server did not answer in time".to_owned())?
            .map_err(|e| format!("cannot connect: {e}"))?;
            let mut handle = tokio::spawn(event_loop.run());
            // The event loop ends at once (with its status) when the session is refused:
            // waiting for the connection alone would wait for the timeout.
            tokio::select! {
                up = session.wait_for_connection() => {
                    if up {
                        Ok((session, handle))
                    } else {
                        handle.abort();
                        Err("the session was refused".to_owned())
                    }
                }
                ended = &mut handle => Err(match ended {
                    Ok(status) => format!("the session was refused: {status}"),
                    Err(_) => "the session's event loop failed".to_owned(),
                }),
                () = tokio::time::sleep(timeout) => {
                    handle.abort();
                    Err("the session did not open in time".to_owned())
                }
            }
        });
        match connected {
            Ok(s) => {
                self.session = Some(s);
                Ok(())
            }
            Err(message) => Err(TransportError::new(message)),
        }
    }

    fn is_connected(&self) -> bool {
        self.session
            .as_ref()
            .is_some_and(|(_, handle)| !handle.is_finished())
    }

    fn read(&mut self, nodes: &[&str]) -> Result<Vec<Reading>, TransportError> {
        let Some((session, _)) = &self.session else {
            return Err(TransportError::new("not connected"));
        };
        let session = session.clone();
        let ids: Vec<ReadValueId> = nodes
            .iter()
            .map(|n| self.node(n).map(ReadValueId::from))
            .collect::<Result<_, _>>()?;
        let timeout = self.timeout;
        let result = self.runtime.block_on(async {
            tokio::time::timeout(
                timeout,
                session.read(&ids, TimestampsToReturn::Neither, READ_MAX_AGE_MS),
            )
            .await
        });
        match result {
            Ok(Ok(values)) => Ok(values
                .iter()
                .map(|dv| {
                    let code = dv.status.map_or(0, |s| s.bits());
                    let good = dv.status.is_none_or(|s| s.is_good());
                    Reading {
                        values: numbers(dv.value.as_ref()),
                        quality: if good {
                            Quality::Good
                        } else {
                            Quality::Bad { code }
                        },
                    }
                })
                .collect()),
            // The server answered with a fault of the service: every value is bad, and the
            // session stays.
            Ok(Err(e)) if !is_connection_loss(e.status()) => Ok(nodes
                .iter()
                .map(|_| Reading {
                    values: Vec::new(),
                    quality: Quality::Bad {
                        code: e.status().bits(),
                    },
                })
                .collect()),
            Ok(Err(e)) => Err(self.lost(format!("read failed: {e}"))),
            Err(_) => Err(self.lost("read timed out".to_owned())),
        }
    }

    fn write(&mut self, values: &[(&str, Value)]) -> Result<Vec<WriteStatus>, TransportError> {
        let Some((session, _)) = &self.session else {
            return Err(TransportError::new("not connected"));
        };
        let session = session.clone();
        let writes: Vec<WriteValue> = values
            .iter()
            .map(|(n, v)| {
                self.node(n).map(|node_id| WriteValue {
                    node_id,
                    attribute_id: AttributeId::Value as u32,
                    index_range: NumericRange::None,
                    value: data_value(v),
                })
            })
            .collect::<Result<_, _>>()?;
        let timeout = self.timeout;
        let result = self
            .runtime
            .block_on(async { tokio::time::timeout(timeout, session.write(&writes)).await });
        match result {
            Ok(Ok(statuses)) => Ok(values
                .iter()
                .enumerate()
                .map(|(i, _)| match statuses.get(i) {
                    Some(s) if s.is_good() => WriteStatus::Accepted,
                    Some(s) => WriteStatus::Refused { code: s.bits() },
                    // A server that answers fewer results than writes took none of the rest.
                    None => WriteStatus::Refused {
                        code: StatusCode::BadUnexpectedError.bits(),
                    },
                })
                .collect()),
            // A fault of the service: the server refused every write, and the session stays.
            Ok(Err(e)) if !is_connection_loss(e.status()) => Ok(values
                .iter()
                .map(|_| WriteStatus::Refused {
                    code: e.status().bits(),
                })
                .collect()),
            Ok(Err(e)) => Err(self.lost(format!("write failed: {e}"))),
            Err(_) => Err(self.lost("write timed out".to_owned())),
        }
    }

    fn disconnect(&mut self) {
        if let Some((session, handle)) = self.session.take() {
            let timeout = self.timeout;
            let _ = self
                .runtime
                .block_on(async { tokio::time::timeout(timeout, session.disconnect()).await });
            handle.abort();
        }
    }
}
