#!/usr/bin/env bash
# A bounded fault campaign (fixed seed): every run must keep every invariant. Uses
# target/debug/fps from the tests (no second build); small grids keep it within ~3 min.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
target/debug/fps campaign --runs "${CAMPAIGN_RUNS:-24}" --seed "${CAMPAIGN_SEED:-1000}" \
    --max-fpus 37 --max-faults 3 --max-steps 2 --jobs 2 --quiet \
    --out target/campaign-failures
echo "campaign: $(( $(date +%s) - start )) s"
