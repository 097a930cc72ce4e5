//! The transport: an `lsp-server` [`Connection`] (stdio or in memory) → decoded requests and
//! notifications → [`Engine`] calls → responses and `publishDiagnostics` notifications.
//!
//! A malformed or unanswerable message is answered with an error response (requests) or a
//! `window/logMessage` (notifications); only a broken connection ends the loop early.

use lsp_server::{Connection, ErrorCode, Message, Notification, Request, RequestId, Response};
use lsp_types::notification::{
    DidChangeTextDocument, DidCloseTextDocument, DidOpenTextDocument, LogMessage,
    Notification as _, PublishDiagnostics,
};
use lsp_types::request::{
    DocumentSymbolRequest, Formatting, GotoDefinition, HoverRequest, Request as _,
};
use lsp_types::{
    DocumentSymbolResponse, GotoDefinitionResponse, HoverProviderCapability, LogMessageParams,
    MessageType, OneOf, PublishDiagnosticsParams, ServerCapabilities, ServerInfo,
    TextDocumentSyncCapability, TextDocumentSyncKind, Uri,
};
use serde::Serialize;
use serde::de::DeserializeOwned;

use super::{Engine, LspError};
use crate::check::CheckOptions;

/// What the server can do, as announced in its `initialize` response.
pub fn capabilities() -> ServerCapabilities {
    ServerCapabilities {
        // Incremental: a keystroke sends one small range, not the whole file.
        text_document_sync: Some(TextDocumentSyncCapability::Kind(
            TextDocumentSyncKind::INCREMENTAL,
        )),
        hover_provider: Some(HoverProviderCapability::Simple(true)),
        document_symbol_provider: Some(OneOf::Left(true)),
        definition_provider: Some(OneOf::Left(true)),
        document_formatting_provider: Some(OneOf::Left(true)),
        ..ServerCapabilities::default()
    }
}

/// Serves over standard input and output until the client shuts the server down.
pub fn serve_stdio(options: CheckOptions) -> Result<(), LspError> {
    let (connection, io_threads) = Connection::stdio();
    serve(&connection, options)?;
    // Dropping the connection closes the writer's channel, so its thread can finish.
    drop(connection);
    io_threads.join()?;
    Ok(())
}

/// Runs the `initialize` handshake, then the message loop until `shutdown` and `exit` (or
/// until the client disconnects).
pub fn serve(connection: &Connection, options: CheckOptions) -> Result<(), LspError> {
    let init = serde_json::json!({
        "capabilities": capabilities(),
        "serverInfo": ServerInfo {
            name: "stlc".to_owned(),
            version: Some(env!("CARGO_PKG_VERSION").to_owned()),
        },
    });
    connection.initialize_finish(connection.initialize_start()?.0, init)?;
    let mut engine = Engine::new(options);
    for message in &connection.receiver {
        match message {
            Message::Request(req) => {
                if connection.handle_shutdown(&req)? {
                    return Ok(());
                }
                let response = answer(&engine, req);
                send(connection, Message::Response(response))?;
            }
            Message::Notification(note) => {
                for out in notify(&mut engine, note) {
                    send(connection, out)?;
                }
            }
            // The server sends no requests, so there is nothing to match a response with.
            Message::Response(_) => {}
        }
    }
    Ok(())
}

fn send(connection: &Connection, message: Message) -> Result<(), LspError> {
    connection
        .sender
        .send(message)
        .map_err(|_| LspError::Disconnected)
}

/// Decodes a request's or notification's parameters.
fn params<P: DeserializeOwned>(method: &str, value: serde_json::Value) -> Result<P, LspError> {
    serde_json::from_value(value).map_err(|source| LspError::Params {
        method: method.to_owned(),
        source,
    })
}

/// The response to one request.
pub fn answer(engine: &Engine, req: Request) -> Response {
    let Request {
        id,
        method,
        params: value,
    } = req;
    let result = match method.as_str() {
        HoverRequest::METHOD => params::<lsp_types::HoverParams>(&method, value).and_then(|p| {
            let at = p.text_document_position_params;
            engine
                .hover(&at.text_document.uri, at.position)
                .and_then(encode)
        }),
        DocumentSymbolRequest::METHOD => params::<lsp_types::DocumentSymbolParams>(&method, value)
            .and_then(|p| {
                engine
                    .document_symbols(&p.text_document.uri)
                    .map(DocumentSymbolResponse::Nested)
                    .and_then(encode)
            }),
        GotoDefinition::METHOD => params::<lsp_types::GotoDefinitionParams>(&method, value)
            .and_then(|p| {
                let at = p.text_document_position_params;
                engine
                    .definition(&at.text_document.uri, at.position)
                    .map(|l| l.map(GotoDefinitionResponse::Scalar))
                    .and_then(encode)
            }),
        Formatting::METHOD => params::<lsp_types::DocumentFormattingParams>(&method, value)
            .and_then(|p| engine.format(&p.text_document.uri).and_then(encode)),
        _ => {
            return error_response(
                id,
                ErrorCode::MethodNotFound,
                format!("unknown method `{method}`"),
            );
        }
    };
    match result {
        Ok(value) => Response::new_ok(id, value),
        Err(e @ (LspError::Params { .. } | LspError::NotOpen { .. })) => {
            error_response(id, ErrorCode::InvalidParams, message_chain(&e))
        }
        Err(e) => error_response(id, ErrorCode::InternalError, message_chain(&e)),
    }
}

fn error_response(id: RequestId, code: ErrorCode, message: String) -> Response {
    Response::new_err(id, code as i32, message)
}

fn encode(value: impl Serialize) -> Result<serde_json::Value, LspError> {
    serde_json::to_value(value).map_err(LspError::Encode)
}

/// `invalid parameters for `x`: missing field `y`` — the error and its causes on one line.
fn message_chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        s.push_str(&format!(": {c}"));
        cause = c.source();
    }
    s
}

/// The messages one notification causes: the document's diagnostics after an open or a
/// change, empty diagnostics after a close, and a log message for a notification that failed.
pub fn notify(engine: &mut Engine, note: Notification) -> Vec<Message> {
    match handle_notification(engine, note) {
        Ok(out) => out,
        Err(e) => vec![notification::<LogMessage>(LogMessageParams {
            typ: MessageType::WARNING,
            message: message_chain(&e),
        })],
    }
}

fn handle_notification(engine: &mut Engine, note: Notification) -> Result<Vec<Message>, LspError> {
    let Notification {
        method,
        params: value,
    } = note;
    let uri = match method.as_str() {
        DidOpenTextDocument::METHOD => {
            let p: lsp_types::DidOpenTextDocumentParams = params(&method, value)?;
            let doc = p.text_document;
            engine.open(&doc.uri, doc.text, doc.version);
            doc.uri
        }
        DidChangeTextDocument::METHOD => {
            let p: lsp_types::DidChangeTextDocumentParams = params(&method, value)?;
            engine.change(
                &p.text_document.uri,
                p.text_document.version,
                &p.content_changes,
            )?;
            p.text_document.uri
        }
        DidCloseTextDocument::METHOD => {
            let p: lsp_types::DidCloseTextDocumentParams = params(&method, value)?;
            engine.close(&p.text_document.uri)?;
            // Clears the closed file's diagnostics in the client's problem list.
            return Ok(vec![publish(p.text_document.uri, Vec::new(), None)]);
        }
        // `initialized`, `$/cancelRequest`, `didSave` and others need no answer.
        _ => return Ok(Vec::new()),
    };
    let diagnostics = engine.diagnostics(&uri)?;
    let version = engine.version(&uri);
    Ok(vec![publish(uri, diagnostics, version)])
}

fn publish(uri: Uri, diagnostics: Vec<lsp_types::Diagnostic>, version: Option<i32>) -> Message {
    notification::<PublishDiagnostics>(PublishDiagnosticsParams {
        uri,
        diagnostics,
        version,
    })
}

fn notification<N: lsp_types::notification::Notification>(params: N::Params) -> Message {
    Message::Notification(Notification::new(N::METHOD.to_owned(), params))
}
