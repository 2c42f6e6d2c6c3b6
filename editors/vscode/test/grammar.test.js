// Tokenises every `specs/*.safe` of the repository with the TextMate grammar (the same engine
// VS Code uses: vscode-textmate + vscode-oniguruma) and fails if any non-whitespace token gets
// only the root scope `source.safespec`, i.e. the grammar does not know it.
'use strict';

const test = require('node:test');
const assert = require('node:assert');
const fs = require('node:fs');
const path = require('node:path');
const vsctm = require('vscode-textmate');
const oniguruma = require('vscode-oniguruma');

const root = path.resolve(__dirname, '..', '..', '..');
const grammarPath = path.resolve(__dirname, '..', 'syntaxes', 'safespec.tmLanguage.json');

async function loadGrammar() {
  const wasm = fs.readFileSync(path.join(path.dirname(require.resolve('vscode-oniguruma')), 'onig.wasm'));
  await oniguruma.loadWASM(wasm.buffer.slice(wasm.byteOffset, wasm.byteOffset + wasm.byteLength));
  const registry = new vsctm.Registry({
    onigLib: Promise.resolve({
      createOnigScanner: (patterns) => new oniguruma.OnigScanner(patterns),
      createOnigString: (s) => new oniguruma.OnigString(s),
    }),
    loadGrammar: async (scopeName) =>
      scopeName === 'source.safespec' ? vsctm.parseRawGrammar(fs.readFileSync(grammarPath, 'utf8'), grammarPath) : null,
  });
  return registry.loadGrammar('source.safespec');
}

/** Every token of `text` as { line, text, scopes }. */
function tokenize(grammar, text) {
  const out = [];
  let state = vsctm.INITIAL;
  text.split(/\r?\n/).forEach((line, i) => {
    const r = grammar.tokenizeLine(line, state);
    for (const t of r.tokens) {
      out.push({ line: i + 1, text: line.slice(t.startIndex, t.endIndex), scopes: t.scopes });
    }
    state = r.ruleStack;
  });
  return out;
}

test('every token of specs/*.safe gets a scope', async () => {
  const grammar = await loadGrammar();
  const dir = path.join(root, 'specs');
  const files = fs.readdirSync(dir).filter((f) => f.endsWith('.safe')).sort();
  assert.ok(files.length >= 4, `expected the shipped specs in ${dir}, found ${files.length}`);
  const unscoped = [];
  let tokens = 0;
  for (const f of files) {
    for (const t of tokenize(grammar, fs.readFileSync(path.join(dir, f), 'utf8'))) {
      tokens += 1;
      if (t.text.trim() !== '' && t.scopes.length === 1) {
        unscoped.push(`${f}:${t.line}: ${JSON.stringify(t.text)}`);
      }
    }
  }
  assert.deepStrictEqual(unscoped, [], `tokens with only the root scope:\n${unscoped.join('\n')}`);
  assert.ok(tokens > 100);
});

test('the grammar tells keywords, names, primes, numbers and comments apart', async () => {
  const grammar = await loadGrammar();
  const scope = (line, word) => {
    const t = tokenize(grammar, line).find((x) => x.text === word);
    assert.ok(t, `${word} in ${line}`);
    return t.scopes[t.scopes.length - 1];
  };
  assert.match(scope("state x: real in [0, 1] // m", 'state'), /^storage\.type/);
  assert.match(scope("state x: real in [0, 1] // m", 'x'), /^variable\.other/);
  assert.match(scope("state x: real in [0, 1] // m", 'real'), /^support\.type/);
  assert.match(scope("state x: real in [0, 1] // m", '1'), /^constant\.numeric/);
  assert.match(scope("state x: real in [0, 1] // m", '// m'), /^comment\.line/);
  assert.match(scope("dynamics { x' = min(x, 1) }", "x'"), /^variable\.other\.next/);
  assert.match(scope("dynamics { x' = min(x, 1) }", 'min'), /^support\.function\.builtin/);
  assert.match(scope("verify { p: Pmax(F unsafe) <= 0.1 }", 'Pmax'), /^support\.function\.property/);
  // A name that merely starts like a keyword is a name.
  assert.match(scope("state states: bool", 'states'), /^variable\.other/);
});
