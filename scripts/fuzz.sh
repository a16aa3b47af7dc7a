#!/usr/bin/env bash
# Fuzzes the scenario front end and the URDF reader (docs/reliability.md): builds
# crates/nnadapt-sim/examples/fuzz_scenario.rs in release and runs it,
# 1,000,000 executions unless --execs says otherwise; other arguments
# (--seed S, --from I, --threads T, --replay INPUT_SEED) are passed through.
# Prints the summary; exits non-zero on any panic or broken contract (the
# inputs are written to target/fuzz-crashes/).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet -p nnadapt-sim --example fuzz_scenario
args=("$@")
[[ " $* " == *" --execs "* || " $* " == *" --replay "* ]] || args=(--execs 1000000 "${args[@]}")
exec target/release/examples/fuzz_scenario "${args[@]}"
