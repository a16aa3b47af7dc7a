#!/usr/bin/env bash
# Sets up .venv and runs every test: the Rust crates' (unit, property, doc;
# the core also built alone, without optional features) and the Python
# package's (API, CLI end to end, the paper's claims, the comparison, the C
# ABI with its C examples compiled by the system compiler).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh test,plot,parquet
# The reports are checked in a real headless browser (tests/test_reports_in_browser.py): Debian's
# Chromium, installed here when this runs as root with apt-get; without it those tests skip, saying so.
if ! command -v chromium >/dev/null && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "== apt-get install chromium (for the reports' browser checks)"
  export DEBIAN_FRONTEND=noninteractive
  apt-get install -y -q chromium >/dev/null 2>&1 || { apt-get update -q >/dev/null 2>&1 && apt-get install -y -q chromium >/dev/null 2>&1; } \
    || echo "test.sh: could not install chromium; the browser checks of the reports will be skipped"
fi
# The C ABI's optimised build (pytest's C tests link it) is mostly one long single-threaded link-time
# optimisation: it runs beside the debug builds below (another profile, another lock) and pytest's own
# `cargo build --release -p nnadapt-capi` then finds it done, or waits for it. Its output is that call's.
echo "== cargo build --release -p nnadapt-capi, in the background (set-up took ${SECONDS} s)"
cargo build --release -p nnadapt-capi --quiet >/dev/null 2>&1 &
capi=$!
trap 'kill "$capi" 2>/dev/null || true' EXIT
echo "== cargo build -p nnadapt-core --no-default-features (the core alone: no serde, no I/O, no threads)"
cargo build -p nnadapt-core --no-default-features --quiet
echo "== cargo test (nnadapt-core, nnadapt-sim, nnadapt-capi: its header test fails on a stale include/nnadapt.h; ${SECONDS} s so far)"
cargo test -p nnadapt-core -p nnadapt-sim -p nnadapt-capi --quiet
echo "== pytest (Python package and CLI; ${SECONDS} s so far)"
.venv/bin/python -m pytest -q "$@"
echo "== all tests passed in ${SECONDS} s"
