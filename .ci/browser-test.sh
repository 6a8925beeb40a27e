#!/usr/bin/env bash
# The live view (`--web`) in a real browser: Debian's chromium driven over the DevTools
# protocol by playwright-core (from npm, pinned by .ci/browser/package-lock.json), against
# the debug `fps` the tests built (no second build). Screenshots and the frame rate go to
# target/browser-test/.
set -euo pipefail
cd "$(dirname "$0")/.."
# Only what is missing: a machine may have another nodejs that brings its own npm (and
# conflicts with Debian's npm package).
need=()
command -v chromium >/dev/null || need+=(chromium)
command -v npm >/dev/null || need+=(nodejs npm)
if [ ${#need[@]} -gt 0 ]; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
fi
(cd .ci/browser && npm ci --no-audit --no-fund --silent)
out=target/browser-test
rm -rf "$out"
node .ci/browser/view-test.mjs target/debug/fps harness/tests/web/full-grid-collision.toml "$out" 2
