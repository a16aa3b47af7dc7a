#!/usr/bin/env bash
# Sets up .venv and reproduces the paper's six experiments into results/paper
# (figures, metrics, report.html and report.md). Extra arguments go to
# `nnadapt reproduce`, e.g. --only 3b,3c or --set controller.gamma_f=0.05.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh   # the default extras: also what `nnadapt study` and `tune` need
.venv/bin/nnadapt reproduce --out results/paper --force "$@"
