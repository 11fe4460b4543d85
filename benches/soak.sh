#!/usr/bin/env bash
# The long CLI soak of issue "Reliability": 2 000 seeded random command lines (inputs, flags,
# outputs, injected faults), none of which may hang, panic, litter or clobber.
#   bash benches/soak.sh [CASES] [SEED]
set -euo pipefail
cd "$(dirname "$0")/.."
TNVS_SOAK_CASES="${1:-2000}" TNVS_SOAK_SEED="${2:-1}" cargo test --release --locked --test soak -- --nocapture
