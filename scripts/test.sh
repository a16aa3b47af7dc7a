#!/usr/bin/env bash
# Sets up .venv and runs every test: the Rust crates' (unit, property, doc;
# the core also built alone, without optional features) and the Python
# package's (API, CLI end to end, the paper's claims, the comparison, the C
# ABI with its C examples compiled by the system compiler).
set -euo pipefail
cd "$(dirname "$0")/.."
# The set-up's release build keeps one core of two busy: its longest steps (nnadapt-sim's code
# generation, one codegen unit, then the link-time optimisation) are single-threaded. So beside it
# run the Rust tests' debug builds and the C ABI's optimised build that pytest's C tests link (then
# the core's lanes test in that profile), each in another profile (another folder, another lock):
# `release-capi` is the release profile under another name (Cargo.toml; the tests' `capi_dir` builds
# in NNADAPT_CAPI_PROFILE). Waited for below.
mkdir -p target
export NNADAPT_CAPI_PROFILE=release-capi
echo "== in the background: cargo test --no-run, the core alone (no serde, no I/O, no threads), the C ABI, the core's lanes test optimised"
# Each in its own process group (set -m), which the exit trap ends whole: Ctrl-C or a failure here
# leaves no build running that would hold a lock on the next try.
set -m
( cargo build -p nnadapt-core --no-default-features --quiet \
  && cargo test --no-run -p nnadapt-core -p nnadapt-sim -p nnadapt-capi --features nnadapt-sim/lanes8 --quiet \
  && cargo check --tests -p nnadapt-sim --quiet ) >target/test-builds.log 2>&1 &  # the tests also compile without lanes8
builds=$!
# Then, in that optimised profile, the core's lanes test: lanes keep each trajectory's bits in an
# optimised build too, not only in the debug build of the tests above.
( cargo build --profile "$NNADAPT_CAPI_PROFILE" -p nnadapt-capi --quiet \
  && cargo test --no-run --profile "$NNADAPT_CAPI_PROFILE" -p nnadapt-core --test lanes --quiet ) >target/capi-build.log 2>&1 &
capi=$!
# The reports are checked in a real headless browser (tests/test_reports_in_browser.py): Debian's
# Chromium, installed when this runs as root with apt-get (without it those tests skip, saying so).
# Only its download runs beside the builds: packages are unpacked below, once no compiler runs.
browser=
if ! command -v chromium >/dev/null && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "== apt-get: downloading chromium (for the reports' browser checks), in the background"
  export DEBIAN_FRONTEND=noninteractive
  ( apt-get install -y -q --download-only chromium >/dev/null 2>&1 \
    || { apt-get update -q >/dev/null 2>&1 && apt-get install -y -q --download-only chromium >/dev/null 2>&1; } ) &
  browser=$!
fi
set +m
trap 'for g in $builds $capi ${browser:-}; do kill -- -"$g" 2>/dev/null || true; done' EXIT
bash scripts/setup.sh test,plot,parquet
echo "== waiting for the Rust tests' builds (set-up took ${SECONDS} s)"
wait "$builds" || { cat target/test-builds.log; echo "test.sh: the Rust tests' builds failed (above)"; exit 1; }
[ ! -s target/test-builds.log ] || cat target/test-builds.log  # their warnings
echo "== cargo test (nnadapt-core, nnadapt-sim, nnadapt-capi: its header test fails on a stale include/nnadapt.h; ${SECONDS} s so far)"
cargo test -p nnadapt-core -p nnadapt-sim -p nnadapt-capi --features nnadapt-sim/lanes8 --quiet
echo "== waiting for the C ABI's build (${SECONDS} s so far)"
wait "$capi" || { cat target/capi-build.log; echo "test.sh: the C ABI's build or the optimised lanes test's build failed (above)"; exit 1; }
[ ! -s target/capi-build.log ] || cat target/capi-build.log
echo "== cargo test --profile $NNADAPT_CAPI_PROFILE -p nnadapt-core --test lanes (the lanes' bits, optimised)"
cargo test --profile "$NNADAPT_CAPI_PROFILE" -p nnadapt-core --test lanes --quiet
if [ -n "$browser" ]; then
  wait "$browser" || true
  echo "== apt-get install chromium"
  apt-get install -y -q chromium >/dev/null 2>&1 \
    || echo "test.sh: could not install chromium; the browser checks of the reports will be skipped"
fi
trap - EXIT
# One pytest worker per core, at most four (each test may start its own threads, workers or a browser);
# a file's tests stay on one worker, so its module-scoped fixtures run once. Arguments that need one
# process (-n 0, --pdb, -s, -p no:xdist, ...) run pytest as given.
workers=$(nproc 2>/dev/null || echo 2); [ "$workers" -le 4 ] || workers=4
xdist=(-n "$workers" --dist loadfile)
for a in "$@"; do
  case "$a" in -n*|--numprocesses*|--dist*|--pdb|--trace|-s|--capture=no|no:xdist|-pno:xdist) xdist=(); workers=1 ;; esac
done
echo "== pytest on $workers worker(s) (Python package and CLI; ${SECONDS} s so far)"
.venv/bin/python -m pytest -q "${xdist[@]}" "$@"
echo "== all tests passed in ${SECONDS} s"
