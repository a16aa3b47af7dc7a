#!/usr/bin/env bash
# Sets up .venv and runs every test: the Rust crates' (unit, property, doc;
# the core also built alone, without optional features) and the Python
# package's (API, CLI end to end, the paper's claims, the comparison, the C
# ABI with its C examples compiled by the system compiler).
set -euo pipefail
cd "$(dirname "$0")/.."
# The set-up's release build keeps one core of two busy: its longest steps (nnadapt-sim's code
# generation, one codegen unit, then the link-time optimisation) are single-threaded. So beside it
# run the Rust tests' debug builds and the C ABI's optimised build that pytest's C tests link, each
# in another profile (another folder, another lock): `release-capi` is the release profile under
# another name (Cargo.toml; the tests' `capi_dir` builds in NNADAPT_CAPI_PROFILE). Waited for below.
mkdir -p target
export NNADAPT_CAPI_PROFILE=release-capi
echo "== in the background: cargo test --no-run, the core alone (no serde, no I/O, no threads), the C ABI"
( cargo build -p nnadapt-core --no-default-features --quiet \
  && cargo test --no-run -p nnadapt-core -p nnadapt-sim -p nnadapt-capi --quiet ) >target/test-builds.log 2>&1 &
builds=$!
cargo build --profile "$NNADAPT_CAPI_PROFILE" -p nnadapt-capi --quiet >target/capi-build.log 2>&1 &
capi=$!
trap 'kill $builds $capi ${browser:-} 2>/dev/null || true' EXIT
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
echo "== waiting for the Rust tests' builds (set-up took ${SECONDS} s)"
wait "$builds" || { cat target/test-builds.log; echo "test.sh: the Rust tests' builds failed (above)"; exit 1; }
echo "== cargo test (nnadapt-core, nnadapt-sim, nnadapt-capi: its header test fails on a stale include/nnadapt.h; ${SECONDS} s so far)"
cargo test -p nnadapt-core -p nnadapt-sim -p nnadapt-capi --quiet
# One pytest worker per core, at most four (each test may start its own threads, workers or a browser);
# a file's tests stay on one worker, so its module-scoped fixtures run once. `-n 0` runs them in-process.
workers=$(nproc 2>/dev/null || echo 2); [ "$workers" -le 4 ] || workers=4
[ -z "$browser" ] || wait "$browser" || true
echo "== waiting for the C ABI's build (${SECONDS} s so far)"
wait "$capi" || { cat target/capi-build.log; echo "test.sh: the C ABI's build failed (above)"; exit 1; }
echo "== pytest on $workers workers (Python package and CLI; ${SECONDS} s so far)"
.venv/bin/python -m pytest -q -n "$workers" --dist loadfile "$@"
echo "== all tests passed in ${SECONDS} s"
