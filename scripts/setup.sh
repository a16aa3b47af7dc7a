#!/usr/bin/env bash
# Creates the virtual environment .venv (once) and installs nnadapt into it,
# building the Rust core. Needs Python >= 3.10 and a Rust toolchain (cargo).
# Usage: scripts/setup.sh [EXTRAS]   e.g. scripts/setup.sh test,plot,parquet
# The default installs what every command of the README needs (study and tune: the study extra).
set -euo pipefail
cd "$(dirname "$0")/.."
extras="${1:-plot,parquet,study}"
py="${PYTHON:-python3}"

command -v "$py" >/dev/null || { echo "setup: $py not found; install Python >= 3.10 (or set PYTHON=...)" >&2; exit 2; }
"$py" -c 'import sys; sys.exit(sys.version_info < (3, 10))' \
  || { echo "setup: Python >= 3.10 needed, found $("$py" --version 2>&1)" >&2; exit 2; }
command -v cargo >/dev/null || { echo "setup: cargo not found; install a Rust toolchain (https://rustup.rs)" >&2; exit 2; }

if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv with $("$py" --version 2>&1)"
  "$py" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
echo "setup: building and installing nnadapt[$extras] (the first optimised build of the Rust core takes about 10 minutes on 2 cores)"
.venv/bin/python -m pip install --quiet -e ".[$extras]"
