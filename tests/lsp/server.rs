//! The transport over an in-memory connection: the handshake, diagnostics published after
//! open, change and close, requests answered, bad messages answered with errors, and a
//! clean shutdown.

use lsp_server::{Connection, Message, Notification, Request, RequestId, Response};
use serde_json::{Value, json};
use stlc::CheckOptions;

use super::support::{json as pretty, uri, warm_water};

/// A client connected to a server running on its own thread.
struct Client {
    conn: Connection,
    server: std::thread::JoinHandle<Result<(), stlc::lsp::LspError>>,
    next_id: i32,
}

impl Client {
    fn start() -> Client {
        Client::start_with(json!({ "capabilities": {} }))
    }

    /// A client whose `initialize` request has `init` as its parameters.
    fn start_with(init: Value) -> Client {
        let (server_side, conn) = Connection::memory();
        let server =
            std::thread::spawn(move || stlc::lsp::serve(&server_side, CheckOptions::default()));
        let mut client = Client {
            conn,
            server,
            next_id: 0,
        };
        let init = client.request("initialize", init);
        assert!(init.response_result.is_ok());
        client.notify("initialized", json!({}));
        client
    }

    fn request(&mut self, method: &str, params: Value) -> Response {
        self.next_id += 1;
        let id = RequestId::from(self.next_id);
        self.conn
            .sender
            .send(Message::Request(Request::new(
                id.clone(),
                method.to_owned(),
                params,
            )))
            .expect("the server is running");
        match self.conn.receiver.recv().expect("an answer") {
            Message::Response(r) if r.id == id => r,
            other => panic!("expected the response to {method}, got {other:?}"),
        }
    }

    fn notify(&self, method: &str, params: Value) {
        self.conn
            .sender
            .send(Message::Notification(Notification::new(
                method.to_owned(),
                params,
            )))
            .expect("the server is running");
    }

    fn next_notification(&self) -> Notification {
        match self.conn.receiver.recv().expect("a notification") {
            Message::Notification(n) => n,
            other => panic!("expected a notification, got {other:?}"),
        }
    }

    fn shutdown(mut self) {
        let r = self.request("shutdown", Value::Null);
        assert!(r.response_result.is_ok());
        self.notify("exit", Value::Null);
        self.server.join().expect("no panic").expect("a clean exit");
    }
}

#[test]
fn a_session_from_initialize_to_exit() {
    let mut client = Client::start();
    let uri = uri();
    client.notify(
        "textDocument/didOpen",
        json!({ "textDocument": { "uri": uri, "languageId": "stl", "version": 1, "text": warm_water() } }),
    );
    let opened = client.next_notification();
    assert_eq!(opened.method, "textDocument/publishDiagnostics");
    assert_eq!(opened.params["diagnostics"], json!([]));
    // One keystroke that breaks the spec: `y` → `yy` in `phi1`.
    client.notify(
        "textDocument/didChange",
        json!({
            "textDocument": { "uri": uri, "version": 2 },
            "contentChanges": [{ "range": { "start": { "line": 14, "character": 34 }, "end": { "line": 14, "character": 34 } }, "text": "y" }],
        }),
    );
    let changed = client.next_notification();
    let hover = client.request(
        "textDocument/hover",
        json!({ "textDocument": { "uri": uri }, "position": { "line": 3, "character": 6 } }),
    );
    let unknown = client.request("textDocument/unknown", json!({}));
    let bad = client.request("textDocument/hover", json!(3));
    client.notify(
        "textDocument/didClose",
        json!({ "textDocument": { "uri": uri } }),
    );
    let closed = client.next_notification();
    // Closed twice: a logged warning, and the server keeps serving.
    client.notify(
        "textDocument/didClose",
        json!({ "textDocument": { "uri": uri } }),
    );
    let twice = client.next_notification();
    let not_open = client.request(
        "textDocument/documentSymbol",
        json!({ "textDocument": { "uri": uri } }),
    );
    insta::assert_snapshot!(
        [
            ("change", pretty(&changed)),
            ("hover", pretty(&hover)),
            ("unknown method", pretty(&unknown)),
            ("bad params", pretty(&bad)),
            ("close", pretty(&closed)),
            ("close twice", pretty(&twice)),
            ("request after close", pretty(&not_open)),
        ]
        .map(|(what, body)| format!("----- {what}\n{body}\n"))
        .concat()
    );
    client.shutdown();
}

#[test]
fn settings_come_from_initialization_options_and_configuration_changes() {
    let mut client = Client::start_with(json!({
        "capabilities": {},
        "initializationOptions": { "stlc": { "lints": { "strict_inequality": "deny" } } },
    }));
    let uri = uri();
    let text =
        "period 60 s;\ninput u : kW in [0, 26.5];\nspec s = always[0 s, 10 min] (u > 0.001 kW);\n";
    client.notify(
        "textDocument/didOpen",
        json!({ "textDocument": { "uri": uri, "languageId": "stl", "version": 1, "text": text } }),
    );
    let denied = client.next_notification();
    assert_eq!(denied.params["diagnostics"][0]["severity"], json!(1));
    client.notify(
        "workspace/didChangeConfiguration",
        json!({ "settings": { "stlc": { "lints": { "strict_inequality": "allow" } } } }),
    );
    let allowed = client.next_notification();
    assert_eq!(allowed.method, "textDocument/publishDiagnostics");
    assert_eq!(allowed.params["diagnostics"], json!([]));
    client.notify(
        "workspace/didChangeConfiguration",
        json!({ "settings": { "stlc": { "end": "soon" } } }),
    );
    let refused = client.next_notification();
    let rename = client.request(
        "textDocument/rename",
        json!({ "textDocument": { "uri": uri }, "position": { "line": 2, "character": 30 }, "newName": "s" }),
    );
    let tokens = client.request(
        "textDocument/semanticTokens/full",
        json!({ "textDocument": { "uri": uri } }),
    );
    let data = tokens.response_result.expect("tokens");
    assert!(data["data"].as_array().is_some_and(|d| !d.is_empty()));
    insta::assert_snapshot!(
        [
            ("refused settings", pretty(&refused)),
            ("refused rename", pretty(&rename))
        ]
        .map(|(what, body)| format!("----- {what}\n{body}\n"))
        .concat()
    );
    client.shutdown();
}

/// One framed JSON-RPC message, as a client writes it to the server's stdin.
fn frame(message: &Value) -> Vec<u8> {
    let body = message.to_string();
    format!("Content-Length: {}\r\n\r\n{body}", body.len()).into_bytes()
}

#[test]
fn the_binary_serves_over_stdio_and_exits_cleanly() {
    use std::io::{Read, Write};
    use std::process::{Command, Stdio};

    let mut child = Command::new(env!("CARGO_BIN_EXE_stlc"))
        .arg("lsp")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("the binary starts");
    let text = "period 60 s;\noutput y : degC;\nspec p = always[0 s, 1 min] (y >= zz);\n";
    let session = [
        json!({ "jsonrpc": "2.0", "id": 1, "method": "initialize", "params": { "capabilities": {} } }),
        json!({ "jsonrpc": "2.0", "method": "initialized", "params": {} }),
        json!({ "jsonrpc": "2.0", "method": "textDocument/didOpen", "params": { "textDocument": {
            "uri": uri(), "languageId": "stl", "version": 1, "text": text } } }),
        json!({ "jsonrpc": "2.0", "id": 2, "method": "shutdown" }),
        json!({ "jsonrpc": "2.0", "method": "exit" }),
    ];
    let mut stdin = child.stdin.take().expect("piped");
    for message in &session {
        stdin.write_all(&frame(message)).expect("the server reads");
    }
    drop(stdin);
    let mut out = String::new();
    child
        .stdout
        .take()
        .expect("piped")
        .read_to_string(&mut out)
        .expect("the server writes UTF-8");
    let status = child.wait().expect("the server exits");
    assert!(status.success(), "exit status {status}");
    // The initialize result, the diagnostics of the open file, the shutdown result.
    assert_eq!(out.matches("Content-Length").count(), 3, "{out}");
    assert!(out.contains("stlc::check::unknown_name"), "{out}");
}
