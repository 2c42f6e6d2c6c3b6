// Renders the picture in the README: a spec highlighted by this extension's TextMate grammar
// (vscode-textmate, as VS Code does), with what the real language server (`safespec lsp`,
// spoken to over stdio here) publishes and answers: its diagnostics as squiggles and a
// problems list, a hover, and the `verify` code lenses after running them. It is an HTML page
// drawn in VS Code's dark colours, not a screenshot of VS Code itself.
//
//   node screenshot/render.js SAFESPEC_BIN SPEC OUT.html   (then: chromium --headless --screenshot)
'use strict';

const fs = require('node:fs');
const path = require('node:path');
const { spawn } = require('node:child_process');
const vsctm = require('vscode-textmate');
const oniguruma = require('vscode-oniguruma');

const [bin, specPath, outPath] = process.argv.slice(2);
const original = fs.readFileSync(specPath, 'utf8');
// One deliberate slip, so that there is a diagnostic to show: an unused constant (a warning,
// so the spec still checks and its `verify` lenses can run on this very text).
const text = original.replace('const eps = 0.01\n', 'const eps = 0.01\nconst slip = 0.02\n');

function lspSession(text) {
  return new Promise((resolve, reject) => {
    const p = spawn(bin, ['lsp'], { stdio: ['pipe', 'pipe', 'inherit'] });
    let buf = Buffer.alloc(0);
    let id = 0;
    const waiting = new Map();
    let onDiagnostics = null;
    p.stdout.on('data', (chunk) => {
      buf = Buffer.concat([buf, chunk]);
      for (;;) {
        const sep = buf.indexOf('\r\n\r\n');
        if (sep < 0) return;
        const len = Number(/Content-Length: (\d+)/.exec(buf.slice(0, sep).toString())[1]);
        if (buf.length < sep + 4 + len) return;
        const msg = JSON.parse(buf.slice(sep + 4, sep + 4 + len).toString());
        buf = buf.slice(sep + 4 + len);
        if (msg.method === 'textDocument/publishDiagnostics' && onDiagnostics) onDiagnostics(msg.params.diagnostics);
        else if (msg.id !== undefined && !msg.method && waiting.has(msg.id)) waiting.get(msg.id)(msg.result);
      }
    });
    const send = (m) => {
      const body = JSON.stringify({ jsonrpc: '2.0', ...m });
      p.stdin.write(`Content-Length: ${Buffer.byteLength(body)}\r\n\r\n${body}`);
    };
    const call = (method, params) => new Promise((res) => { id += 1; waiting.set(id, res); send({ id, method, params }); });
    const uri = 'file:///specs/egg_table.safe';
    (async () => {
      await call('initialize', { processId: null, rootUri: null, capabilities: {} });
      send({ method: 'initialized', params: {} });
      const diagnostics = new Promise((res) => { onDiagnostics = res; });
      send({ method: 'textDocument/didOpen', params: { textDocument: { uri, languageId: 'safespec', version: 1, text } } });
      const diags = await diagnostics;
      const at = (needle, shift) => {
        const i = text.indexOf(needle) + shift;
        const before = text.slice(0, i);
        return { line: before.split('\n').length - 1, character: i - before.lastIndexOf('\n') - 1 };
      };
      const hoverPos = at('1 - eps', 5);
      const hover = await call('textDocument/hover', { textDocument: { uri }, position: hoverPos });
      let lenses = await call('textDocument/codeLens', { textDocument: { uri } });
      if (lenses.length) {
        const c = lenses[0].command;
        await call('workspace/executeCommand', { command: c.command, arguments: c.arguments });
        lenses = await call('textDocument/codeLens', { textDocument: { uri } });
      }
      await call('shutdown', null);
      send({ method: 'exit' });
      resolve({ diags, hover, hoverPos, lenses });
    })().catch(reject);
  });
}

async function grammar() {
  const wasm = fs.readFileSync(path.join(path.dirname(require.resolve('vscode-oniguruma')), 'onig.wasm'));
  await oniguruma.loadWASM(wasm.buffer.slice(wasm.byteOffset, wasm.byteOffset + wasm.byteLength));
  const file = path.resolve(__dirname, '..', 'syntaxes', 'safespec.tmLanguage.json');
  const registry = new vsctm.Registry({
    onigLib: Promise.resolve({
      createOnigScanner: (p) => new oniguruma.OnigScanner(p),
      createOnigString: (s) => new oniguruma.OnigString(s),
    }),
    loadGrammar: async () => vsctm.parseRawGrammar(fs.readFileSync(file, 'utf8'), file),
  });
  return registry.loadGrammar('source.safespec');
}

// VS Code's Dark+ colours by scope prefix.
const colours = [
  ['comment', '#6a9955'], ['string', '#ce9178'], ['constant.numeric', '#b5cea8'], ['constant.language', '#569cd6'],
  ['storage.type', '#569cd6'], ['keyword.other.spec', '#c586c0'], ['keyword.other.block', '#c586c0'], ['keyword.control', '#c586c0'],
  ['keyword.operator', '#d4d4d4'], ['keyword.other', '#569cd6'], ['support.type', '#4ec9b0'], ['support.function', '#dcdcaa'],
  ['entity.name', '#4ec9b0'], ['variable.other.next', '#4fc1ff'], ['variable', '#9cdcfe'], ['punctuation', '#d4d4d4'],
];
const colour = (scopes) => {
  const s = scopes[scopes.length - 1];
  const hit = colours.find(([p]) => s.startsWith(p));
  return hit ? hit[1] : '#d4d4d4';
};
const esc = (s) => s.replace(/&/g, '&amp;').replace(/</g, '&lt;').replace(/>/g, '&gt;');

(async () => {
  const { diags, hover, hoverPos, lenses } = await lspSession(text);
  const g = await grammar();
  const lines = text.split('\n');
  let state = vsctm.INITIAL;
  const rows = lines.map((line, i) => {
    const r = g.tokenizeLine(line, state);
    state = r.ruleStack;
    const squiggles = diags.filter((d) => d.range.start.line === i);
    const html = r.tokens.map((t) => {
      const piece = line.slice(t.startIndex, t.endIndex);
      const hit = squiggles.find((d) => t.startIndex < d.range.end.character && t.endIndex > d.range.start.character);
      const wave = hit && hit.severity === 1 ? '#f14c4c' : '#cca700';
      const deco = hit ? `text-decoration: underline wavy ${wave}; text-underline-offset: 3px;` : '';
      return `<span style="color:${colour(t.scopes)};${deco}">${esc(piece)}</span>`;
    }).join('');
    const lens = lenses.filter((l) => l.range.start.line === i).map((l) => `<div class="lens">${esc(l.command.title)}</div>`).join('');
    const hov = hover && hoverPos.line === i
      ? `<div class="hover" style="margin-left:${hoverPos.character + 5}ch">${esc(hover.contents.value).replace(/\n\n/g, '<br>').replace(/`([^`]*)`/g, '<code>$1</code>').replace(/\*\*([^*]*)\*\*/g, '<b>$1</b>')}</div>`
      : '';
    return `${lens}<div class="row"><span class="no">${i + 1}</span>${html || ' '}</div>${hov}`;
  }).join('');
  const problems = diags.map((d) => `<div class="problem">${d.severity === 1 ? '<span class="x">⊗</span>' : '<span class="w">⚠</span>'} ${esc(d.message.split('\n')[0])} <span class="code">${esc(d.code)}</span> <span class="pos">[Ln ${d.range.start.line + 1}, Col ${d.range.start.character + 1}]</span><div class="help">${esc(d.message.split('\n').slice(1).join(' '))}</div></div>`).join('');
  const page = `<!doctype html><meta charset="utf-8"><style>
body { margin:0; background:#1e1e1e; color:#d4d4d4; font:14px/1.45 "DejaVu Sans Mono", monospace; }
.title { background:#252526; color:#ccc; padding:6px 14px; font-family:"DejaVu Sans", sans-serif; font-size:13px; }
.editor { padding:8px 0; white-space:pre; }
.row .no { display:inline-block; width:4ch; color:#858585; text-align:right; margin-right:2ch; }
.lens { margin-left:6ch; color:#999; font-size:12px; font-family:"DejaVu Sans", sans-serif; }
.hover { position:absolute; background:#252526; border:1px solid #454545; padding:6px 10px; white-space:normal; width:22em; font-family:"DejaVu Sans", sans-serif; font-size:13px; box-shadow:0 2px 8px #000; }
.hover code { font-family:"DejaVu Sans Mono", monospace; color:#ce9178; }
.panel { border-top:1px solid #444; background:#1e1e1e; padding:6px 14px; font-family:"DejaVu Sans", sans-serif; font-size:13px; }
.panel .head { color:#ccc; text-transform:uppercase; font-size:11px; margin-bottom:4px; }
.x { color:#f14c4c; } .w { color:#cca700; } .code, .pos { color:#888; } .help { margin-left:1.6em; color:#aaa; }
</style>
<div class="title">egg_table.safe — highlighted by the safespec TextMate grammar; diagnostics, hover and lenses from safespec lsp</div>
<div class="editor">${rows}</div>
<div class="panel"><div class="head">Problems</div>${problems}</div>`;
  fs.writeFileSync(outPath, page);
})().catch((e) => { console.error(e); process.exit(1); });
