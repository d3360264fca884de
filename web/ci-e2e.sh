#!/usr/bin/env bash
# Browser end-to-end test: installs what is missing (wasm target, trunk 0.21.14,
# wasm-bindgen-cli 0.2.130, Debian chromium, playwright-core), builds the page with trunk
# (offline), serves dist/ on 127.0.0.1 and runs web/e2e.mjs. Exits non-zero on failure.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/gaitreach/target}"
export PATH="$HOME/.cargo/bin:$PATH"

rustup target list --installed | grep -qx wasm32-unknown-unknown || rustup target add wasm32-unknown-unknown
if ! trunk --version 2>/dev/null | grep -q '0\.21\.14'; then
  cargo install --locked trunk@0.21.14
fi
if ! wasm-bindgen --version 2>/dev/null | grep -q '0\.2\.130'; then
  cargo install wasm-bindgen-cli@0.2.130   # not --locked: a yanked dependency
fi
if [ ! -x /usr/bin/chromium ]; then
  apt-get update && apt-get install -y chromium
fi
if [ ! -d web/node_modules/playwright-core ]; then
  (cd web && npm ci --no-audit --no-fund)
fi

trunk build --release
node web/e2e.mjs dist "${E2E_OUT:-web/e2e-out}"
