//! The transport: an `lsp-server` [`Connection`] (stdio or in memory) → decoded requests and
//! notifications → [`Engine`] calls → responses and `publishDiagnostics` notifications.
//!
//! A malformed or unanswerable message is answered with an error response (requests) or a
//! `window/logMessage` (notifications); only a broken connection ends the loop early.

use lsp_server::{Connection, ErrorCode, Message, Notification, Request, RequestId, Response};
use lsp_types::notification::{
    DidChangeConfiguration, DidChangeTextDocument, DidCloseTextDocument, DidOpenTextDocument,
    LogMessage, Notification as _, PublishDiagnostics,
};
use lsp_types::request::{
    CodeActionRequest, Completion, DocumentSymbolRequest, Formatting, GotoDefinition, HoverRequest,
    PrepareRenameRequest, RangeFormatting, References, Rename, Request as _,
    SemanticTokensFullRequest,
};
use lsp_types::{
    CodeActionProviderCapability, CompletionOptions, DocumentSymbolResponse,
    GotoDefinitionResponse, HoverProviderCapability, InitializeParams, LogMessageParams,
    MessageType, OneOf, PrepareRenameResponse, PublishDiagnosticsParams, RenameOptions,
    SemanticTokensFullOptions, SemanticTokensOptions, SemanticTokensResult,
    SemanticTokensServerCapabilities, ServerCapabilities, ServerInfo, TextDocumentSyncCapability,
    TextDocumentSyncKind, Uri,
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
        references_provider: Some(OneOf::Left(true)),
        rename_provider: Some(OneOf::Right(RenameOptions {
            prepare_provider: Some(true),
            work_done_progress_options: Default::default(),
        })),
        document_formatting_provider: Some(OneOf::Left(true)),
        document_range_formatting_provider: Some(OneOf::Left(true)),
        code_action_provider: Some(CodeActionProviderCapability::Simple(true)),
        completion_provider: Some(CompletionOptions {
            // After `:` comes a unit; elsewhere the client asks as letters are typed (a
            // space trigger would open the list after every word).
            trigger_characters: Some(vec![":".to_owned()]),
            ..CompletionOptions::default()
        }),
        semantic_tokens_provider: Some(SemanticTokensServerCapabilities::SemanticTokensOptions(
            SemanticTokensOptions {
                legend: super::tokens::legend(),
                full: Some(SemanticTokensFullOptions::Bool(true)),
                range: None,
                work_done_progress_options: Default::default(),
            },
        )),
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

/// Runs the `initialize` handshake (the client's `initializationOptions` are its first
/// settings), then the message loop until `shutdown` and `exit` (or until the client
/// disconnects).
pub fn serve(connection: &Connection, options: CheckOptions) -> Result<(), LspError> {
    let init = serde_json::json!({
        "capabilities": capabilities(),
        "serverInfo": ServerInfo {
            name: "stlc".to_owned(),
            version: Some(env!("CARGO_PKG_VERSION").to_owned()),
        },
    });
    let (id, init_params) = connection.initialize_start()?;
    connection.initialize_finish(id, init)?;
    let mut engine = Engine::new(options);
    for out in initialize(&mut engine, init_params) {
        send(connection, out)?;
    }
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

/// Reads what the engine needs of the `initialize` parameters: the client's snippet support
/// and its `initializationOptions`; a log message when the options are refused.
pub fn initialize(engine: &mut Engine, init_params: serde_json::Value) -> Vec<Message> {
    let params = match params::<InitializeParams>("initialize", init_params) {
        Ok(p) => p,
        Err(e) => return vec![log_warning(&e)],
    };
    let snippets = params
        .capabilities
        .text_document
        .and_then(|t| t.completion)
        .and_then(|c| c.completion_item)
        .and_then(|i| i.snippet_support)
        .unwrap_or(false);
    engine.set_snippet_support(snippets);
    match params.initialization_options {
        Some(settings) => engine
            .configure(&settings)
            .err()
            .map(|e| log_warning(&e))
            .into_iter()
            .collect(),
        None => Vec::new(),
    }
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

/// Decodes the parameters of request `R`, answers them with `f` and encodes the result.
fn on<R: lsp_types::request::Request>(
    value: serde_json::Value,
    f: impl FnOnce(R::Params) -> Result<R::Result, LspError>,
) -> Result<serde_json::Value, LspError> {
    let p = params::<R::Params>(R::METHOD, value)?;
    f(p).and_then(encode)
}

/// The response to one request.
pub fn answer(engine: &Engine, req: Request) -> Response {
    let Request {
        id,
        method,
        params: value,
    } = req;
    let result = match method.as_str() {
        HoverRequest::METHOD => on::<HoverRequest>(value, |p| {
            let at = p.text_document_position_params;
            engine.hover(&at.text_document.uri, at.position)
        }),
        DocumentSymbolRequest::METHOD => on::<DocumentSymbolRequest>(value, |p| {
            engine
                .document_symbols(&p.text_document.uri)
                .map(|s| Some(DocumentSymbolResponse::Nested(s)))
        }),
        GotoDefinition::METHOD => on::<GotoDefinition>(value, |p| {
            let at = p.text_document_position_params;
            engine
                .definition(&at.text_document.uri, at.position)
                .map(|l| l.map(GotoDefinitionResponse::Scalar))
        }),
        References::METHOD => on::<References>(value, |p| {
            let at = p.text_document_position;
            engine.references(
                &at.text_document.uri,
                at.position,
                p.context.include_declaration,
            )
        }),
        PrepareRenameRequest::METHOD => on::<PrepareRenameRequest>(value, |p| {
            engine
                .prepare_rename(&p.text_document.uri, p.position)
                .map(|r| r.map(PrepareRenameResponse::Range))
        }),
        Rename::METHOD => on::<Rename>(value, |p| {
            let at = p.text_document_position;
            engine
                .rename(&at.text_document.uri, at.position, &p.new_name)
                .map(Some)
        }),
        CodeActionRequest::METHOD => on::<CodeActionRequest>(value, |p| {
            engine
                .code_actions(&p.text_document.uri, p.range, p.context.only.as_deref())
                .map(Some)
        }),
        Completion::METHOD => on::<Completion>(value, |p| {
            let at = p.text_document_position;
            engine
                .completion(&at.text_document.uri, at.position)
                .map(|items| Some(lsp_types::CompletionResponse::Array(items)))
        }),
        SemanticTokensFullRequest::METHOD => on::<SemanticTokensFullRequest>(value, |p| {
            engine
                .semantic_tokens(&p.text_document.uri)
                .map(|t| Some(SemanticTokensResult::Tokens(t)))
        }),
        Formatting::METHOD => {
            on::<Formatting>(value, |p| engine.format(&p.text_document.uri).map(Some))
        }
        RangeFormatting::METHOD => on::<RangeFormatting>(value, |p| {
            engine.format_range(&p.text_document.uri, p.range).map(Some)
        }),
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
        // The request was valid, but doing it would break the file: the protocol's code
        // for a refused rename.
        Err(e @ LspError::RenameRefused { .. }) => {
            error_response(id, ErrorCode::RequestFailed, message_chain(&e))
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
        Err(e) => vec![log_warning(&e)],
    }
}

/// A `window/logMessage` warning with the error and its causes.
fn log_warning(e: &dyn std::error::Error) -> Message {
    notification::<LogMessage>(LogMessageParams {
        typ: MessageType::WARNING,
        message: message_chain(e),
    })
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
        DidChangeConfiguration::METHOD => {
            let p: lsp_types::DidChangeConfigurationParams = params(&method, value)?;
            engine.configure(&p.settings)?;
            // Every open document is checked again with the new options.
            let mut out = Vec::new();
            for uri in engine.open_uris() {
                let diagnostics = engine.diagnostics(&uri)?;
                let version = engine.version(&uri);
                out.push(publish(uri, diagnostics, version));
            }
            return Ok(out);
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
