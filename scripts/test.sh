#!/usr/bin/env bash
# Sets up .venv and runs every test: the Rust crates' (unit, property, doc;
# the core also built alone, without optional features) and the Python
# package's (API, CLI end to end, the paper's claims, the comparison, the C
# ABI with its C examples compiled by the system compiler).
set -euo pipefail
cd "$(dirname "$0")/.."
# The set-up's release build keeps one core of two busy: its longest steps (nnadapt-sim's code
# generation, one codegen unit, then the link-time optimisation) are single-threaded. So the Rust
# tests' debug builds (another profile, another lock) run beside it, and are waited for below.
mkdir -p target
echo "== cargo test --no-run and the core alone (no serde, no I/O, no threads), in the background"
( cargo build -p nnadapt-core --no-default-features --quiet \
  && cargo test --no-run -p nnadapt-core -p nnadapt-sim -p nnadapt-capi --quiet ) >target/test-builds.log 2>&1 &
builds=$!
trap 'kill $builds ${browser:-} ${capi:-} 2>/dev/null || true' EXIT
# The reports are checked in a real headless browser (tests/test_reports_in_browser.py): Debian's
# Chromium, installed (in the background, waited for before pytest) when this runs as root with
# apt-get; without it those tests skip, saying so.
browser=
if ! command -v chromium >/dev/null && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "== apt-get install chromium (for the reports' browser checks), in the background"
  export DEBIAN_FRONTEND=noninteractive
  ( apt-get install -y -q chromium >/dev/null 2>&1 || { apt-get update -q >/dev/null 2>&1 && apt-get install -y -q chromium >/dev/null 2>&1; } \
    || echo "test.sh: could not install chromium; the browser checks of the reports will be skipped" ) &
  browser=$!
fi
bash scripts/setup.sh test,plot,parquet
# The C ABI's optimised build (pytest's C tests link it) is mostly one long single-threaded link-time
# optimisation: it runs beside the Rust tests below (another profile, another lock) and pytest's own
# `cargo build --release -p nnadapt-capi` then finds it done, or waits for it. Its output is that call's.
echo "== waiting for the Rust tests' builds (set-up took ${SECONDS} s)"
wait "$builds" || { cat target/test-builds.log; echo "test.sh: the Rust tests' builds failed (above)"; exit 1; }
echo "== cargo build --release -p nnadapt-capi, in the background (${SECONDS} s so far)"
cargo build --release -p nnadapt-capi --quiet >/dev/null 2>&1 &
capi=$!
echo "== cargo test (nnadapt-core, nnadapt-sim, nnadapt-capi: its header test fails on a stale include/nnadapt.h; ${SECONDS} s so far)"
cargo test -p nnadapt-core -p nnadapt-sim -p nnadapt-capi --quiet
# One pytest worker per core, at most four (each test may start its own threads, workers or a browser);
# a file's tests stay on one worker, so its module-scoped fixtures run once. `-n 0` runs them in-process.
workers=$(nproc 2>/dev/null || echo 2); [ "$workers" -le 4 ] || workers=4
[ -z "$browser" ] || wait "$browser" || true
echo "== pytest on $workers workers (Python package and CLI; ${SECONDS} s so far)"
.venv/bin/python -m pytest -q -n "$workers" --dist loadfile "$@"
echo "== all tests passed in ${SECONDS} s"
