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
        let (server_side, conn) = Connection::memory();
        let server =
            std::thread::spawn(move || stlc::lsp::serve(&server_side, CheckOptions::default()));
        let mut client = Client {
            conn,
            server,
            next_id: 0,
        };
        let init = client.request("initialize", json!({ "capabilities": {} }));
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
