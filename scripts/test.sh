#!/usr/bin/env bash
# Sets up .venv and runs every test: the Rust crates' (unit, property, doc;
# the core also built alone, without optional features) and the Python
# package's (API, CLI end to end, the paper's claims, the comparison, the C
# ABI with its C examples compiled by the system compiler).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh test,plot,parquet
echo "== cargo build -p nnadapt-core --no-default-features (the core alone: no serde, no I/O, no threads)"
cargo build -p nnadapt-core --no-default-features --quiet
echo "== cargo test (nnadapt-core, nnadapt-sim, nnadapt-capi: its header test fails on a stale include/nnadapt.h)"
cargo test -p nnadapt-core -p nnadapt-sim -p nnadapt-capi --quiet
echo "== pytest (Python package and CLI)"
.venv/bin/python -m pytest -q "$@"
