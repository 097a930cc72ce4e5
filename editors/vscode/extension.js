// The client: starts `stlc lsp` over stdio for `.stl` files and passes the `stlc.*`
// settings to it, at start (`initializationOptions`) and on every change
// (`workspace/didChangeConfiguration`, which `synchronize.configurationSection` sends).
"use strict";

const vscode = require("vscode");
const { LanguageClient, TransportKind } = require("vscode-languageclient/node");

let client;

/** The `stlc` section of the settings, as the server reads it (docs/editor.md). */
function settings() {
  const config = vscode.workspace.getConfiguration("stlc");
  return {
    stlc: {
      params: config.get("params", {}),
      end: config.get("end", null) || undefined,
      lints: config.get("lints", {}),
    },
  };
}

function activate(context) {
  const command = vscode.workspace.getConfiguration("stlc").get("path", "stlc");
  const server = { command, args: ["lsp"], transport: TransportKind.stdio };
  client = new LanguageClient(
    "stlc",
    "stlc",
    server,
    {
      documentSelector: [{ scheme: "file", language: "stl" }],
      initializationOptions: settings(),
      synchronize: { configurationSection: "stlc" },
    },
  );
  context.subscriptions.push(client);
  return client.start();
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
