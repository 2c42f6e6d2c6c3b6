//! The server loop: documents, debounced analysis, request dispatch.

use crate::analysis::Analysis;
use crate::lens::{self, Outcome, VERIFY_COMMAND};
use crate::{complete, diagnostics, hover, navigate, outline, text};
use crossbeam_channel::{select, Sender};
use lsp_server::{Connection, ErrorCode, Message, Notification, Request, RequestId, Response};
use lsp_types::*;
use serde::de::DeserializeOwned;
use serde_json::Value as Json;
use std::collections::HashMap;
use std::time::{Duration, Instant};

/// How long a change waits for the next one before it is analysed and diagnosed.
pub const DEBOUNCE: Duration = Duration::from_millis(100);

/// How long the loop sleeps when nothing is due (it wakes for every message anyway).
const IDLE: Duration = Duration::from_secs(3600);

/// What the server can do, as told to the client in `initialize`.
pub fn capabilities() -> ServerCapabilities {
    ServerCapabilities {
        text_document_sync: Some(TextDocumentSyncCapability::Options(TextDocumentSyncOptions {
            open_close: Some(true),
            change: Some(TextDocumentSyncKind::INCREMENTAL),
            ..TextDocumentSyncOptions::default()
        })),
        hover_provider: Some(HoverProviderCapability::Simple(true)),
        definition_provider: Some(OneOf::Left(true)),
        references_provider: Some(OneOf::Left(true)),
        document_highlight_provider: Some(OneOf::Left(true)),
        rename_provider: Some(OneOf::Right(RenameOptions { prepare_provider: Some(true), work_done_progress_options: Default::default() })),
        completion_provider: Some(CompletionOptions {
            trigger_characters: Some(vec!["{".into(), "[".into(), " ".into()]),
            ..CompletionOptions::default()
        }),
        document_formatting_provider: Some(OneOf::Left(true)),
        document_symbol_provider: Some(OneOf::Left(true)),
        folding_range_provider: Some(FoldingRangeProviderCapability::Simple(true)),
        code_lens_provider: Some(CodeLensOptions { resolve_provider: Some(false) }),
        execute_command_provider: Some(ExecuteCommandOptions {
            commands: vec![VERIFY_COMMAND.to_string()],
            work_done_progress_options: Default::default(),
        }),
        ..ServerCapabilities::default()
    }
}

/// One open document.
struct Doc {
    uri: Uri,
    version: i32,
    text: String,
    /// When the pending change is due for analysis (`None`: `current` is up to date).
    due: Option<Instant>,
    /// The analysis of `text` (stale while `due` is set).
    current: Analysis,
    /// While `current` does not parse: the last analysis that did.
    good: Option<Analysis>,
    /// The outcomes of the last `safespec.verify` on this exact text.
    verified: Option<Vec<Outcome>>,
}

impl Doc {
    fn new(uri: Uri, version: i32, text: String) -> Doc {
        let current = Analysis::new(text.clone());
        Doc { uri, version, text, due: None, current, good: None, verified: None }
    }

    /// Bring `current` up to date with `text`; returns whether it was re-analysed.
    fn refresh(&mut self) -> bool {
        if self.due.take().is_none() {
            return false;
        }
        let new = Analysis::new(self.text.clone());
        if new.parsed() {
            self.good = None;
            self.current = new;
        } else if self.current.parsed() {
            self.good = Some(std::mem::replace(&mut self.current, new));
        } else {
            self.current = new;
        }
        true
    }

    /// The analysis features answer from: the current one if it parsed, else the last good.
    fn features(&self) -> &Analysis {
        if self.current.parsed() {
            &self.current
        } else {
            self.good.as_ref().unwrap_or(&self.current)
        }
    }
}

/// The server's state.
struct Server<'c> {
    conn: &'c Connection,
    docs: HashMap<String, Doc>,
    lens_refresh: bool,
    next_id: i32,
    /// Where verification threads send their outcomes.
    done: Sender<Verified>,
}

/// A finished `safespec.verify`: the request to answer and the text's version it ran on.
struct Verified {
    id: RequestId,
    key: String,
    version: i32,
    result: Result<Vec<Outcome>, String>,
}

/// A failed request: its LSP error code and message.
type Failure = (i32, String);

fn params<T: DeserializeOwned>(v: Json) -> Result<T, Failure> {
    serde_json::from_value(v).map_err(|e| (ErrorCode::InvalidParams as i32, e.to_string()))
}

fn failed(msg: impl Into<String>) -> Failure {
    (ErrorCode::RequestFailed as i32, msg.into())
}

/// Serve on `conn` until the client shuts down (or disconnects).
pub fn serve(conn: &Connection) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let caps = serde_json::to_value(capabilities())?;
    let init = conn.initialize(caps)?;
    let init: InitializeParams = serde_json::from_value(init).unwrap_or_default();
    let lens_refresh =
        init.capabilities.workspace.as_ref().and_then(|w| w.code_lens.as_ref()).and_then(|c| c.refresh_support).unwrap_or(false);
    let (done, finished) = crossbeam_channel::unbounded();
    let mut server = Server { conn, docs: HashMap::new(), lens_refresh, next_id: 0, done };
    loop {
        let wait = server.docs.values().filter_map(|d| d.due).min().map_or(IDLE, |due| due.saturating_duration_since(Instant::now()));
        select! {
            recv(conn.receiver) -> msg => match msg {
                Err(_) => return Ok(()),
                Ok(Message::Request(req)) => {
                    if conn.handle_shutdown(&req)? {
                        return Ok(());
                    }
                    server.request(req);
                }
                Ok(Message::Notification(n)) => {
                    if n.method == "exit" {
                        return Ok(());
                    }
                    server.notification(n);
                }
                Ok(Message::Response(_)) => {}
            },
            recv(finished) -> v => {
                if let Ok(v) = v {
                    server.verified(v);
                }
            },
            default(wait) => server.flush_due(),
        }
    }
}

impl Server<'_> {
    fn send(&self, msg: Message) {
        // A closed channel means the client is gone; the loop ends on the next receive.
        let _ = self.conn.sender.send(msg);
    }

    fn publish(&self, doc: &Doc) {
        let params = PublishDiagnosticsParams {
            uri: doc.uri.clone(),
            diagnostics: diagnostics::to_lsp(&doc.current, &doc.uri),
            version: Some(doc.version),
        };
        self.send(Notification::new("textDocument/publishDiagnostics".into(), params).into());
    }

    /// Analyse and diagnose every document whose change is due.
    fn flush_due(&mut self) {
        let now = Instant::now();
        let due: Vec<String> = self.docs.iter().filter(|(_, d)| d.due.is_some_and(|t| t <= now)).map(|(k, _)| k.clone()).collect();
        for key in due {
            if let Some(doc) = self.docs.get_mut(&key) {
                doc.refresh();
            }
            if let Some(doc) = self.docs.get(&key) {
                self.publish(doc);
            }
        }
    }

    /// The document `uri`, analysed up to date (diagnostics published if that took a new analysis).
    fn doc(&mut self, uri: &Uri) -> Result<&Doc, Failure> {
        let key = uri.as_str().to_string();
        let refreshed = self.docs.get_mut(&key).ok_or_else(|| failed(format!("{} is not open", uri.as_str())))?.refresh();
        let doc = self.docs.get(&key).ok_or_else(|| failed("document closed"))?;
        if refreshed {
            self.publish(doc);
        }
        Ok(doc)
    }

    fn notification(&mut self, n: Notification) {
        match n.method.as_str() {
            "textDocument/didOpen" => {
                let Ok(p) = params::<DidOpenTextDocumentParams>(n.params) else { return };
                let doc = Doc::new(p.text_document.uri, p.text_document.version, p.text_document.text);
                self.publish(&doc);
                self.docs.insert(doc.uri.as_str().to_string(), doc);
            }
            "textDocument/didChange" => {
                let Ok(p) = params::<DidChangeTextDocumentParams>(n.params) else { return };
                let Some(doc) = self.docs.get_mut(p.text_document.uri.as_str()) else { return };
                for change in p.content_changes {
                    text::apply_change(&mut doc.text, change.range, &change.text);
                }
                doc.version = p.text_document.version;
                doc.due = Some(Instant::now() + DEBOUNCE);
                doc.verified = None;
            }
            "textDocument/didClose" => {
                let Ok(p) = params::<DidCloseTextDocumentParams>(n.params) else { return };
                if let Some(doc) = self.docs.remove(p.text_document.uri.as_str()) {
                    let clear = PublishDiagnosticsParams { uri: doc.uri, diagnostics: Vec::new(), version: None };
                    self.send(Notification::new("textDocument/publishDiagnostics".into(), clear).into());
                }
            }
            _ => {}
        }
    }

    fn request(&mut self, req: Request) {
        let id = req.id.clone();
        let response = match self.answer(req) {
            Ok(None) => return,
            Ok(Some(v)) => Response::new_ok(id, v),
            Err((code, message)) => Response::new_err(id, code, message),
        };
        self.send(response.into());
    }

    /// A verification finished: answer its request, keep the outcomes for the lenses if the
    /// text is still the one verified, and ask the client to redraw the lenses.
    fn verified(&mut self, v: Verified) {
        let response = match v.result {
            Ok(outcomes) => {
                if let Some(d) = self.docs.get_mut(&v.key).filter(|d| d.version == v.version && d.due.is_none()) {
                    d.verified = Some(outcomes.clone());
                }
                if self.lens_refresh {
                    self.next_id += 1;
                    let id = RequestId::from(format!("safespec-lens-{}", self.next_id));
                    self.send(Request::new(id, "workspace/codeLens/refresh".into(), Json::Null).into());
                }
                Response::new_ok(v.id, outcomes)
            }
            Err(message) => Response::new_err(v.id, ErrorCode::RequestFailed as i32, message),
        };
        self.send(response.into());
    }

    /// The answer to `req`: `Ok(None)` when it is sent later (a verification).
    fn answer(&mut self, req: Request) -> Result<Option<Json>, Failure> {
        let json = |v: Result<Json, serde_json::Error>| v.map(Some).map_err(|e| (ErrorCode::InternalError as i32, e.to_string()));
        match req.method.as_str() {
            "textDocument/hover" => {
                let p: HoverParams = params(req.params)?;
                let doc = self.doc(&p.text_document_position_params.text_document.uri)?;
                let a = doc.features();
                let offset = a.index.offset(&a.text, p.text_document_position_params.position);
                let hover = hover::hover(a, offset).map(|(md, span)| Hover {
                    contents: HoverContents::Markup(MarkupContent { kind: MarkupKind::Markdown, value: md }),
                    range: Some(a.index.range(&a.text, span)),
                });
                json(serde_json::to_value(hover))
            }
            "textDocument/definition" => {
                let p: GotoDefinitionParams = params(req.params)?;
                let uri = p.text_document_position_params.text_document.uri.clone();
                let doc = self.doc(&uri)?;
                let a = doc.features();
                let offset = a.index.offset(&a.text, p.text_document_position_params.position);
                let loc = navigate::definition(a, offset)
                    .map(|s| GotoDefinitionResponse::Scalar(Location { uri, range: a.index.range(&a.text, s) }));
                json(serde_json::to_value(loc))
            }
            "textDocument/documentHighlight" => {
                let p: DocumentHighlightParams = params(req.params)?;
                let doc = self.doc(&p.text_document_position_params.text_document.uri)?;
                let a = doc.features();
                let offset = a.index.offset(&a.text, p.text_document_position_params.position);
                let spans = navigate::references(a, offset, true);
                let highlights: Vec<DocumentHighlight> = spans
                    .iter()
                    .enumerate()
                    .map(|(i, s)| DocumentHighlight {
                        range: a.index.range(&a.text, *s),
                        kind: Some(if i == 0 { DocumentHighlightKind::WRITE } else { DocumentHighlightKind::READ }),
                    })
                    .collect();
                json(serde_json::to_value(highlights))
            }
            "textDocument/references" => {
                let p: ReferenceParams = params(req.params)?;
                let uri = p.text_document_position.text_document.uri.clone();
                let doc = self.doc(&uri)?;
                let a = doc.features();
                let offset = a.index.offset(&a.text, p.text_document_position.position);
                let locs: Vec<Location> = navigate::references(a, offset, p.context.include_declaration)
                    .into_iter()
                    .map(|s| Location { uri: uri.clone(), range: a.index.range(&a.text, s) })
                    .collect();
                json(serde_json::to_value(locs))
            }
            "textDocument/prepareRename" => {
                let p: TextDocumentPositionParams = params(req.params)?;
                let doc = self.doc(&p.text_document.uri)?;
                let a = &doc.current;
                let offset = a.index.offset(&a.text, p.position);
                let range = navigate::prepare_rename(a, offset).map(|s| PrepareRenameResponse::Range(a.index.range(&a.text, s)));
                json(serde_json::to_value(range))
            }
            "textDocument/rename" => {
                let p: RenameParams = params(req.params)?;
                let uri = p.text_document_position.text_document.uri.clone();
                let doc = self.doc(&uri)?;
                let a = &doc.current;
                let offset = a.index.offset(&a.text, p.text_document_position.position);
                let spans = navigate::rename(a, offset, &p.new_name).map_err(failed)?;
                let edits =
                    spans.into_iter().map(|s| TextEdit { range: a.index.range(&a.text, s), new_text: p.new_name.clone() }).collect();
                #[expect(clippy::mutable_key_type, reason = "lsp-types keys workspace edits by Uri, which caches its parse")]
                let changes = HashMap::from([(uri, edits)]);
                json(serde_json::to_value(WorkspaceEdit { changes: Some(changes), ..WorkspaceEdit::default() }))
            }
            "textDocument/completion" => {
                let p: CompletionParams = params(req.params)?;
                let doc = self.doc(&p.text_document_position.text_document.uri)?;
                let offset = doc.current.index.offset(&doc.text, p.text_document_position.position);
                let items = complete::complete(&doc.text, offset, Some(doc.features()).filter(|a| a.parsed()));
                json(serde_json::to_value(CompletionResponse::Array(items)))
            }
            "textDocument/formatting" => {
                let p: DocumentFormattingParams = params(req.params)?;
                let doc = self.doc(&p.text_document.uri)?;
                // Exactly `safespec fmt`: the same library call on the same text.
                let formatted = safespec_lang::format_source(&doc.text).map_err(|d| failed(format!("cannot format: {}", d.message)))?;
                let edits = if formatted == doc.text {
                    Vec::new()
                } else {
                    let end = doc.current.index.end(&doc.text);
                    vec![TextEdit { range: Range::new(Position::new(0, 0), end), new_text: formatted }]
                };
                json(serde_json::to_value(edits))
            }
            "textDocument/documentSymbol" => {
                let p: DocumentSymbolParams = params(req.params)?;
                let doc = self.doc(&p.text_document.uri)?;
                json(serde_json::to_value(DocumentSymbolResponse::Nested(outline::document_symbols(doc.features()))))
            }
            "textDocument/foldingRange" => {
                let p: FoldingRangeParams = params(req.params)?;
                let doc = self.doc(&p.text_document.uri)?;
                json(serde_json::to_value(outline::folding_ranges(doc.features())))
            }
            "textDocument/codeLens" => {
                let p: CodeLensParams = params(req.params)?;
                let doc = self.doc(&p.text_document.uri)?;
                json(serde_json::to_value(lens::lenses(&doc.current, doc.uri.as_str(), doc.verified.as_deref())))
            }
            "workspace/executeCommand" => {
                let p: ExecuteCommandParams = params(req.params)?;
                if p.command != VERIFY_COMMAND {
                    return Err(failed(format!("unknown command `{}`", p.command)));
                }
                let uri = p.arguments.first().and_then(Json::as_str).ok_or_else(|| failed("safespec.verify takes the document's URI"))?;
                let uri: Uri = uri.parse().map_err(|_| failed("not a URI"))?;
                let doc = self.doc(&uri)?;
                let file = uri.path().as_str().rsplit('/').next().unwrap_or("spec").to_string();
                // Model checking may take a while: it runs on its own thread, and the answer
                // (with the lenses' refresh) goes out when it is done; the loop keeps serving.
                let job = Verified { id: req.id.clone(), key: uri.as_str().to_string(), version: doc.version, result: Err(String::new()) };
                let (text, done) = (doc.text.clone(), self.done.clone());
                std::thread::spawn(move || {
                    let result = lens::run_verify(&file, &text);
                    let _ = done.send(Verified { result, ..job });
                });
                Ok(None)
            }
            _ => Err((ErrorCode::MethodNotFound as i32, format!("unhandled method {}", req.method))),
        }
    }
}
