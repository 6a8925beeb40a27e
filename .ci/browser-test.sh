#!/usr/bin/env bash
# The live view (`--web`) in a real browser: Debian's chromium driven over the DevTools
# protocol by playwright-core (from npm, pinned by .ci/browser/package-lock.json), against
# the debug `fps` the tests built (no second build). Screenshots and the frame rate go to
# target/browser-test/.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v chromium >/dev/null || ! command -v npm >/dev/null; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium nodejs npm >/dev/null
fi
(cd .ci/browser && npm ci --no-audit --no-fund --silent)
out=target/browser-test
rm -rf "$out"
node .ci/browser/view-test.mjs target/debug/fps harness/tests/web/full-grid-collision.toml "$out" 2
