//! `safespec lsp` driven over stdio with JSON-RPC, as an editor would: initialize, open
//! documents (with and without errors), diagnostics compared with `safespec check`, hover,
//! definition, references, rename, completion, formatting compared with `safespec fmt`,
//! outline, folding, `verify` code lenses compared with `safespec verify`, a change that breaks
//! the syntax (the last good analysis keeps answering), shutdown and exit.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::Duration;

/// A guard against a hung server, not a timing assertion.
const WAIT: Duration = Duration::from_secs(60);

struct Client {
    child: Child,
    stdin: ChildStdin,
    incoming: Receiver<Value>,
    next_id: i64,
    /// Notifications and server requests seen while waiting for something else.
    backlog: Vec<Value>,
}

impl Client {
    fn start() -> Client {
        let mut child = Command::new(env!("CARGO_BIN_EXE_safespec"))
            .args(["lsp", "--stdio"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start safespec lsp");
        let stdin = child.stdin.take().unwrap();
        let stdout = child.stdout.take().unwrap();
        let (tx, incoming) = channel();
        std::thread::spawn(move || {
            let mut r = BufReader::new(stdout);
            loop {
                let mut len = None;
                loop {
                    let mut line = String::new();
                    if r.read_line(&mut line).unwrap_or(0) == 0 {
                        return;
                    }
                    let line = line.trim_end();
                    if line.is_empty() {
                        break;
                    }
                    if let Some(v) = line.strip_prefix("Content-Length: ") {
                        len = v.parse::<usize>().ok();
                    }
                }
                let mut body = vec![0; len.expect("Content-Length header")];
                r.read_exact(&mut body).unwrap();
                if tx.send(serde_json::from_slice::<Value>(&body).unwrap()).is_err() {
                    return;
                }
            }
        });
        Client { child, stdin, incoming, next_id: 0, backlog: Vec::new() }
    }

    fn send(&mut self, msg: &Value) {
        let body = serde_json::to_string(msg).unwrap();
        write!(self.stdin, "Content-Length: {}\r\n\r\n{body}", body.len()).unwrap();
        self.stdin.flush().unwrap();
    }

    fn notify(&mut self, method: &str, params: Value) {
        self.send(&json!({"jsonrpc": "2.0", "method": method, "params": params}));
    }

    /// Send a request and wait for its response (the whole response object).
    fn call(&mut self, method: &str, params: Value) -> Value {
        self.next_id += 1;
        let id = self.next_id;
        self.send(&json!({"jsonrpc": "2.0", "id": id, "method": method, "params": params}));
        loop {
            let msg = self.incoming.recv_timeout(WAIT).expect("server answers");
            if msg.get("id") == Some(&json!(id)) && msg.get("method").is_none() {
                return msg;
            }
            self.backlog.push(msg);
        }
    }

    /// The result of a request that must succeed.
    fn ok(&mut self, method: &str, params: Value) -> Value {
        let r = self.call(method, params);
        assert!(r.get("error").is_none(), "{method} failed: {r}");
        r["result"].clone()
    }

    /// The next diagnostics published for `uri` (from the backlog first).
    fn diagnostics(&mut self, uri: &str) -> Vec<Value> {
        let is_ours = |m: &Value| m["method"] == "textDocument/publishDiagnostics" && m["params"]["uri"] == uri;
        if let Some(i) = self.backlog.iter().position(is_ours) {
            return self.backlog.remove(i)["params"]["diagnostics"].as_array().unwrap().clone();
        }
        loop {
            let msg = self.incoming.recv_timeout(WAIT).expect("diagnostics are published");
            if is_ours(&msg) {
                return msg["params"]["diagnostics"].as_array().unwrap().clone();
            }
            self.backlog.push(msg);
        }
    }

    fn open(&mut self, uri: &str, text: &str) -> Vec<Value> {
        self.notify("textDocument/didOpen", json!({"textDocument": {"uri": uri, "languageId": "safespec", "version": 1, "text": text}}));
        self.diagnostics(uri)
    }

    fn initialize(&mut self) -> Value {
        let caps = json!({"workspace": {"codeLens": {"refreshSupport": true}}});
        let r = self.ok("initialize", json!({"processId": null, "rootUri": null, "capabilities": caps}));
        self.notify("initialized", json!({}));
        r
    }

    fn shutdown(mut self) {
        let r = self.call("shutdown", Value::Null);
        assert!(r.get("error").is_none(), "{r}");
        self.notify("exit", Value::Null);
        let status = self.child.wait().unwrap();
        assert!(status.success(), "server exit status {status}");
    }
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The codes `safespec check --error-format json FILE` reports, sorted: those of the JSON
/// diagnostics and of a size limit (`error: safespec::E0530: …`, printed as text).
fn check_codes(path: &Path) -> Vec<String> {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec")).args(["check", "--error-format", "json"]).arg(path).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let limits = stderr.lines().filter_map(|l| l.strip_prefix("error: ")?.split(": ").next().filter(|c| c.starts_with("safespec::E")));
    let limits: Vec<String> = limits.map(str::to_string).collect();
    let mut codes: Vec<String> = stderr
        .lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .filter_map(|v| v["code"].as_str().map(str::to_string))
        .filter(|c| !c.is_empty())
        .chain(limits)
        .collect();
    codes.sort();
    codes
}

fn codes_of(diags: &[Value]) -> Vec<String> {
    let mut codes: Vec<String> = diags.iter().map(|d| d["code"].as_str().unwrap().to_string()).collect();
    codes.sort();
    codes
}

/// The LSP position of the `nth` occurrence of `needle` in `text` (plus `shift` characters).
fn pos(text: &str, needle: &str, nth: usize, shift: usize) -> Value {
    let offset = text.match_indices(needle).nth(nth).unwrap_or_else(|| panic!("{needle} #{nth}")).0 + shift;
    let before = &text[..offset];
    let line = before.matches('\n').count();
    let col = before.rsplit('\n').next().unwrap().encode_utf16().count();
    json!({"line": line, "character": col})
}

fn at(uri: &str, p: Value) -> Value {
    json!({"textDocument": {"uri": uri}, "position": p})
}

/// Whole-word occurrences of `name` outside `//` comments (an independent count of uses).
fn word_count(text: &str, name: &str) -> usize {
    let word = |c: Option<char>| c.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_');
    text.lines()
        .map(|l| l.split("//").next().unwrap())
        .map(|l| l.match_indices(name).filter(|(i, _)| !word(l[..*i].chars().last()) && !word(l[i + name.len()..].chars().next())).count())
        .sum()
}

/// Apply whole-document or ranged edits to `text` (the edits the server returns).
fn apply(text: &str, edits: &[Value]) -> String {
    let offset = |p: &Value| {
        let (line, ch) = (p["line"].as_u64().unwrap() as usize, p["character"].as_u64().unwrap() as usize);
        let start: usize = text.split_inclusive('\n').take(line).map(str::len).sum();
        let rest = &text[start.min(text.len())..];
        let mut units = 0;
        let mut idx = rest.len();
        for (i, c) in rest.char_indices() {
            if units >= ch || c == '\n' {
                idx = i;
                break;
            }
            units += c.len_utf16();
        }
        start + idx
    };
    let mut spans: Vec<(usize, usize, String)> = edits
        .iter()
        .map(|e| (offset(&e["range"]["start"]), offset(&e["range"]["end"]), e["newText"].as_str().unwrap().to_string()))
        .collect();
    spans.sort_by_key(|s| std::cmp::Reverse(s.0));
    let mut out = text.to_string();
    for (s, e, t) in spans {
        out.replace_range(s..e, &t);
    }
    out
}

#[test]
fn a_session_over_stdio() {
    let egg_path = root().join("specs/egg_table.safe");
    let egg = std::fs::read_to_string(&egg_path).unwrap();
    let mut c = Client::start();
    let init = c.initialize();
    for cap in ["hoverProvider", "definitionProvider", "referencesProvider", "completionProvider", "documentFormattingProvider"] {
        assert!(!init["capabilities"][cap].is_null(), "capability {cap}: {init}");
    }

    // A spec with errors: the same codes as `safespec check`.
    let bad_path = root().join("tests/golden/many_errors.safe");
    let bad = std::fs::read_to_string(&bad_path).unwrap();
    let diags = c.open("file:///w/many_errors.safe", &bad);
    let expected = check_codes(&bad_path);
    assert!(expected.len() >= 2, "{expected:?}");
    assert_eq!(codes_of(&diags), expected);
    for d in &diags {
        assert!(d["message"].as_str().unwrap().contains("help: "), "{d}");
        assert!(d["range"]["start"]["line"].is_u64(), "{d}");
    }

    // Related locations: a duplicate points at the first declaration.
    let dup = std::fs::read_to_string(root().join("tests/golden/E0101_duplicate_state.safe")).unwrap();
    let diags = c.open("file:///w/dup.safe", &dup);
    let d = diags.iter().find(|d| d["code"] == "safespec::E0101").expect("E0101");
    let related = d["relatedInformation"].as_array().expect("related information");
    assert_eq!(related[0]["message"], "first declared here", "{d}");
    assert!(related[0]["location"]["range"]["start"]["line"].as_u64() < d["range"]["start"]["line"].as_u64(), "{d}");
    assert_eq!(d["severity"], 1);

    // A good spec: no diagnostics, as `check` says `ok`.
    let uri = "file:///w/egg_table.safe";
    assert_eq!(codes_of(&c.open(uri, &egg)), check_codes(&egg_path));
    assert!(check_codes(&egg_path).is_empty());

    // A spec that checks but asks for more ensemble instances than any command runs: the
    // limit `safespec check` reports, on the spec's name.
    let big = "spec big\nparam p: real in [0, 1]\nparam q: real in [0, 1]\nstate x: real in [0, 1]\n\
        action u: real in [0, 1]\ndynamics { x' = x + p * q * u }\nunsafe x > 1\nensemble { p: grid 2000\n q: grid 2000 }\n";
    let dir = std::env::temp_dir().join(format!("safespec-lsp-big-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("big.safe"), big).unwrap();
    let diags = c.open("file:///w/big.safe", big);
    let expected = check_codes(&dir.join("big.safe"));
    assert_eq!(expected, vec!["safespec::E0530".to_string()]);
    assert_eq!(codes_of(&diags), expected, "{diags:?}");
    assert_eq!(diags[0]["range"]["start"], json!({"line": 0, "character": 5}));
    std::fs::remove_dir_all(&dir).unwrap();

    // Hover: a constant's folded value, a state's domain, a keyword's documentation.
    let h = c.ok("textDocument/hover", at(uri, pos(&egg, "eps:", 0, 1)));
    let text = h["contents"]["value"].as_str().unwrap();
    assert!(text.contains("constant") && text.contains("0.01"), "{text}");
    let h = c.ok("textDocument/hover", at(uri, pos(&egg, "egg ==", 0, 0)));
    let text = h["contents"]["value"].as_str().unwrap();
    assert!(text.contains("state variable") && text.contains("on_table, broken") && text.contains("initial value"), "{text}");
    let h = c.ok("textDocument/hover", at(uri, pos(&egg, "transitions", 0, 2)));
    assert!(h["contents"]["value"].as_str().unwrap().contains("guarded commands"), "{h}");

    // Definition of a use of `broken` is its place in the enum.
    let d = c.ok("textDocument/definition", at(uri, pos(&egg, "broken)", 0, 0)));
    assert_eq!(d["range"]["start"], pos(&egg, "broken}", 0, 0), "{d}");

    // References of `egg`: every whole-word occurrence outside comments.
    let params = json!({"textDocument": {"uri": uri}, "position": pos(&egg, "egg:", 0, 0), "context": {"includeDeclaration": true}});
    let refs = c.ok("textDocument/references", params);
    assert_eq!(refs.as_array().unwrap().len(), word_count(&egg, "egg"), "{refs}");
    let marks = c.ok("textDocument/documentHighlight", at(uri, pos(&egg, "egg:", 0, 0)));
    assert_eq!(marks.as_array().unwrap().len(), word_count(&egg, "egg"), "{marks}");

    // Completion: names in scope inside an expression.
    let labels = |r: &Value| -> Vec<String> { r.as_array().unwrap().iter().map(|i| i["label"].as_str().unwrap().to_string()).collect() };
    let r = c.ok("textDocument/completion", at(uri, pos(&egg, "egg == broken\n", 0, 7)));
    let got = labels(&r);
    for want in ["egg", "eps", "broken", "on_table", "min"] {
        assert!(got.contains(&want.to_string()), "{want} in {got:?}");
    }

    // Outline and folding.
    let syms = c.ok("textDocument/documentSymbol", json!({"textDocument": {"uri": uri}}));
    let names: Vec<&str> = syms.as_array().unwrap().iter().map(|s| s["name"].as_str().unwrap()).collect();
    for want in ["eps", "egg", "push_gently", "transitions", "broken_egg", "verify"] {
        assert!(names.contains(&want), "{want} in {names:?}");
    }
    let folds = c.ok("textDocument/foldingRange", json!({"textDocument": {"uri": uri}}));
    assert!(folds.as_array().unwrap().len() >= 2, "{folds}");

    // Code lenses: `▶ verify` first, then the verdicts `safespec verify` computes.
    let lenses = c.ok("textDocument/codeLens", json!({"textDocument": {"uri": uri}}));
    assert_eq!(lenses.as_array().unwrap().len(), 2, "{lenses}");
    let run = lenses[0]["command"].clone();
    assert!(run["title"].as_str().unwrap().starts_with("▶ verify"), "{run}");
    let outcomes = c.ok("workspace/executeCommand", json!({"command": run["command"], "arguments": run["arguments"]}));
    let cli = Command::new(env!("CARGO_BIN_EXE_safespec")).args(["verify", "--format", "json"]).arg(&egg_path).output().unwrap();
    let cli: Value = serde_json::from_slice(&cli.stdout).unwrap();
    for (o, p) in outcomes.as_array().unwrap().iter().zip(cli["properties"].as_array().unwrap()) {
        assert_eq!(o["name"], p["name"]);
        let verdict = match p["holds"].as_bool() {
            Some(true) => "holds",
            Some(false) => "violated",
            None => "unknown",
        };
        assert_eq!(o["verdict"], verdict, "{o} vs {p}");
        assert_eq!(o["value"], p["value"], "{o} vs {p}");
    }
    let lenses = c.ok("textDocument/codeLens", json!({"textDocument": {"uri": uri}}));
    for l in lenses.as_array().unwrap() {
        let title = l["command"]["title"].as_str().unwrap();
        assert!(title.contains("holds") || title.contains("violated") || title.contains("unknown"), "{title}");
    }

    // Rename: validated, and every occurrence edited.
    let r =
        c.call("textDocument/rename", json!({"textDocument": {"uri": uri}, "position": pos(&egg, "const eps", 0, 6), "newName": "state"}));
    assert!(r.get("error").is_some(), "renaming to a keyword must fail: {r}");
    let r =
        c.call("textDocument/rename", json!({"textDocument": {"uri": uri}, "position": pos(&egg, "const eps", 0, 6), "newName": "egg"}));
    assert!(r.get("error").is_some(), "renaming onto a declared name must fail: {r}");
    let r =
        c.ok("textDocument/rename", json!({"textDocument": {"uri": uri}, "position": pos(&egg, "const eps", 0, 6), "newName": "p_break"}));
    let edits = r["changes"][uri].as_array().unwrap().clone();
    assert_eq!(edits.len(), word_count(&egg, "eps"));
    let renamed = apply(&egg, &edits);
    assert_eq!(word_count(&renamed, "eps"), 0);
    assert_eq!(word_count(&renamed, "p_break"), word_count(&egg, "eps"));

    // Formatting: exactly `safespec fmt` on a messy copy.
    let messy = egg.replace("const eps = 0.01", "const   eps=0.01").replace("  [push_hard]", "        [push_hard]");
    let dir = std::env::temp_dir().join(format!("safespec-lsp-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let messy_path = dir.join("messy.safe");
    std::fs::write(&messy_path, &messy).unwrap();
    let fmt = Command::new(env!("CARGO_BIN_EXE_safespec")).args(["fmt", "--stdout"]).arg(&messy_path).output().unwrap();
    assert!(fmt.status.success());
    let muri = "file:///w/messy.safe";
    c.open(muri, &messy);
    let edits = c.ok("textDocument/formatting", json!({"textDocument": {"uri": muri}, "options": {"tabSize": 2, "insertSpaces": true}}));
    let formatted = apply(&messy, edits.as_array().unwrap());
    assert_ne!(formatted, messy);
    assert_eq!(formatted, String::from_utf8(fmt.stdout).unwrap());
    std::fs::remove_dir_all(&dir).unwrap();

    // A change that breaks the syntax: E0001 is published, hover and definitions still answer.
    let broken = egg.replace("unsafe broken_egg: egg == broken", "unsafe broken_egg: egg == ");
    c.notify("textDocument/didChange", json!({"textDocument": {"uri": uri, "version": 2}, "contentChanges": [{"text": broken}]}));
    let diags = c.diagnostics(uri);
    assert_eq!(codes_of(&diags), vec!["safespec::E0001".to_string()], "{diags:?}");
    let h = c.ok("textDocument/hover", at(uri, pos(&broken, "eps:", 0, 1)));
    assert!(h["contents"]["value"].as_str().unwrap().contains("0.01"), "{h}");
    let d = c.ok("textDocument/definition", at(uri, pos(&broken, "broken)", 0, 0)));
    assert_eq!(d["range"]["start"], pos(&broken, "broken}", 0, 0), "{d}");
    let r = c.ok("textDocument/completion", at(uri, pos(&broken, "egg == \n", 0, 7)));
    assert!(labels(&r).contains(&"on_table".to_string()));
    let r = c.call("textDocument/formatting", json!({"textDocument": {"uri": uri}, "options": {"tabSize": 2, "insertSpaces": true}}));
    assert!(r.get("error").is_some(), "a text with a syntax error is not formatted: {r}");

    // A ranged change that repairs it.
    let p = pos(&broken, "egg == \n", 0, 7);
    c.notify(
        "textDocument/didChange",
        json!({"textDocument": {"uri": uri, "version": 3}, "contentChanges": [{"range": {"start": p, "end": p}, "text": "broken"}]}),
    );
    assert!(c.diagnostics(uri).is_empty());

    c.shutdown();
}

/// `(code, line, column, end line, end column)` of each diagnostic `safespec check
/// --error-format json FILE` reports (1-based, columns in characters), sorted.
fn check_located(path: &Path) -> Vec<(String, u64, u64, u64, u64)> {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec")).args(["check", "--error-format", "json"]).arg(path).output().unwrap();
    let mut v: Vec<_> = String::from_utf8_lossy(&out.stderr)
        .lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .filter(|j| j["code"].as_str().is_some_and(|c| !c.is_empty()))
        .map(|j| {
            let n = |k: &str| j[k].as_u64().unwrap();
            (j["code"].as_str().unwrap().to_string(), n("line"), n("column"), n("end_line"), n("end_column"))
        })
        .collect();
    v.sort();
    v
}

/// The same tuple for LSP diagnostics (0-based lines, UTF-16 columns) on `text`.
fn lsp_located(text: &str, diags: &[Value]) -> Vec<(String, u64, u64, u64, u64)> {
    let lines: Vec<&str> = text.split('\n').collect();
    let chars = |p: &Value| {
        let (line, units) = (p["line"].as_u64().unwrap(), p["character"].as_u64().unwrap());
        let l = lines.get(line as usize).copied().unwrap_or("");
        let mut seen = 0;
        let col = l.chars().take_while(|c| {
            seen += c.len_utf16() as u64;
            seen <= units
        });
        (line + 1, col.count() as u64 + 1)
    };
    let mut v: Vec<_> = diags
        .iter()
        .map(|d| {
            let (l, c) = chars(&d["range"]["start"]);
            let (el, ec) = chars(&d["range"]["end"]);
            (d["code"].as_str().unwrap().to_string(), l, c, el, ec)
        })
        .collect();
    v.sort();
    v
}

#[test]
fn golden_and_shipped_specs_give_the_diagnostics_of_check() {
    let mut c = Client::start();
    c.initialize();
    let mut files: Vec<_> = ["tests/golden", "specs"]
        .iter()
        .flat_map(|d| std::fs::read_dir(root().join(d)).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "safe"))
        .collect();
    files.sort();
    let mut compared = 0;
    for path in &files {
        // LSP carries text: a file that is not UTF-8 cannot be opened by an editor as a spec.
        let Ok(text) = std::fs::read_to_string(path) else { continue };
        let uri = format!("file:///w/{compared}/{}", path.file_name().unwrap().to_string_lossy());
        let got = c.open(&uri, &text);
        assert_eq!(codes_of(&got), check_codes(path), "{}", path.display());
        let located: Vec<Value> = got.iter().filter(|d| d["code"] != "safespec::E0530").cloned().collect();
        assert_eq!(lsp_located(&text, &located), check_located(path), "{}", path.display());
        compared += 1;
    }
    assert!(compared >= 70, "only {compared} specs compared");
    c.shutdown();
}

#[test]
fn a_client_that_breaks_the_protocol_gets_exit_2_and_a_code() {
    for input in ["this is not JSON-RPC\r\n\r\n", "Content-Length: 5\r\n\r\n{oops"] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_safespec"))
            .arg("lsp")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        child.stdin.take().unwrap().write_all(input.as_bytes()).unwrap();
        let out = child.wait_with_output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{input:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains("safespec::E0610"), "{stderr}");
    }
}
