#!/usr/bin/env bash
# Test of the tree-sitter grammar: the committed parser (src/) is what grammar.js generates,
# every shipped spec and every golden spec without a syntax error parses without an ERROR
# node, the golden syntax errors do not all parse, and the highlight query compiles.
# Needs the tree-sitter CLI 0.27 on PATH (`cargo install tree-sitter-cli --locked`, about
# 10 minutes to build) and a C compiler; not part of .ci/run for that reason.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
cd "$here"
tree-sitter generate
git diff --exit-code -- src/ || { echo "src/ is stale: commit what tree-sitter generate wrote"; exit 1; }
good=("$root"/specs/*.safe)
for f in "$root"/tests/golden/*.safe; do
  case "$(basename "$f")" in E000[123]_*) ;; *) good+=("$f") ;; esac
done
stat="$(tree-sitter parse --quiet --stat "${good[@]}" 2>&1 | grep "Total parses" || true)"
echo "$stat"
grep -q "failed parses: 0;" <<<"$stat"
bad="$(tree-sitter parse --quiet --stat "$root"/tests/golden/E0001_*.safe 2>&1 | grep "Total parses" || true)"
echo "syntax errors: $bad"
grep -q "Total parses" <<<"$bad" && ! grep -q "failed parses: 0;" <<<"$bad"
tree-sitter query queries/highlights.scm "$root/specs/egg_table.safe" >/dev/null 2>&1
echo "tree-sitter grammar: ok"
