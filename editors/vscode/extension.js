// The safespec VS Code client: starts `safespec lsp` (setting `safespec.server.path`) and
// talks LSP to it over stdio. Everything else — diagnostics, hover, definitions, references,
// rename, completion, formatting, outline, folding and `verify` code lenses — is the server's.
'use strict';

const vscode = require('vscode');
const { LanguageClient } = require('vscode-languageclient/node');

let client;

function activate(context) {
  const config = vscode.workspace.getConfiguration('safespec');
  const command = config.get('server.path') || 'safespec';
  const args = ['lsp', ...(config.get('server.extraArgs') || [])];
  const serverOptions = { run: { command, args }, debug: { command, args } };
  const clientOptions = { documentSelector: [{ language: 'safespec' }] };
  client = new LanguageClient('safespec', 'safespec language server', serverOptions, clientOptions);
  context.subscriptions.push(
    vscode.workspace.onDidChangeConfiguration((e) => {
      if (e.affectsConfiguration('safespec.server')) {
        vscode.window.showInformationMessage('safespec: reload the window to start the server with the new settings.');
      }
    })
  );
  return client.start();
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
