#!/usr/bin/env bash
# Re-make screenshot/editor.png (the README's picture): render.js speaks to `safespec lsp` and
# highlights specs/egg_table.safe with the grammar into an HTML page; headless Chromium
# (Debian's `chromium` package) photographs it. Needs `npm ci` first and a built safespec:
#   bash editors/vscode/screenshot/make.sh [path/to/safespec]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../../.." && pwd)"
bin="${1:-${CARGO_TARGET_DIR:-$root/target}/debug/safespec}"
page="$(mktemp --suffix=.html)"
trap 'rm -f "$page"' EXIT
node "$here/render.js" "$bin" "$root/specs/egg_table.safe" "$page"
chromium --headless --no-sandbox --disable-gpu --hide-scrollbars --window-size=900,640 \
  --screenshot="$here/editor.png" "file://$page" 2>/dev/null
echo "wrote $here/editor.png"
