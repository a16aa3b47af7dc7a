#!/usr/bin/env bash
# Sets up .venv and runs every test: the Rust core's (unit, property, doc)
# and the Python package's (API, CLI end to end, the paper's claims).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh test,plot,parquet
echo "== cargo test (Rust core)"
cargo test -p nnadapt-core --quiet
echo "== pytest (Python package and CLI)"
.venv/bin/python -m pytest -q "$@"
