#!/usr/bin/env bash
# CI of the VS Code extension: install the locked dependencies (npm registry), test the
# TextMate grammar on every specs/*.safe, and build the .vsix (vsce). Needs node >= 20 and npm.
# About 20 s with a warm npm cache; run from anywhere: `bash editors/vscode/ci.sh`.
set -euo pipefail
cd "$(dirname "$0")"
npm ci --no-audit --no-fund
npm test
npm run package
ls -l ./*.vsix
