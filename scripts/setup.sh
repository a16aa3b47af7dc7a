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
# Packs of 8 runs (the `lanes8` feature) are built where they run: on a CPU with AVX-512 and the
# extensions the core's 8-lane loop is compiled for (nnadapt-sim's pack::avx512 asks the same).
# NNADAPT_LANES8=1 or 0 overrides; docs/performance.md, "Packs of 8 only where AVX-512 runs".
lanes8="${NNADAPT_LANES8:-auto}"
if [ "$lanes8" = auto ]; then
  lanes8=0
  if [ -r /proc/cpuinfo ]; then
    flags=" $(grep -m1 '^flags' /proc/cpuinfo | cut -d: -f2) "
    lanes8=1
    for f in avx2 fma avx512f avx512vl avx512dq avx512bw avx512cd avx512ifma avx512vbmi avx512_vbmi2 \
             avx512_vnni avx512_vpopcntdq avx512_bitalg gfni vaes vpclmulqdq; do
      case "$flags" in *" $f "*) ;; *) lanes8=0 ;; esac
    done
  fi
fi
case "$lanes8" in
  1) export MATURIN_PEP517_ARGS="${MATURIN_PEP517_ARGS:+$MATURIN_PEP517_ARGS }--features lanes8"
     echo "setup: this CPU has AVX-512: the core is built with packs of 8 runs (lanes8; about 4 minutes more)" ;;
  0) ;;
  *) echo "setup: NNADAPT_LANES8 must be 1, 0 or auto, got '$lanes8'" >&2; exit 2 ;;
esac
echo "setup: building and installing nnadapt[$extras] (the first optimised build of the Rust core takes about 10 minutes on 2 cores)"
.venv/bin/python -m pip install --quiet -e ".[$extras]"
