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
# Packs of 8 runs (the `lanes8` feature) are built where they run: an x86-64 CPU with AVX-512
# and the extensions the core's 8-lane loop is compiled for (nnadapt-core's cpu::AVX512, here in
# Linux's spelling). NNADAPT_LANES8=1 or 0 overrides; docs/performance.md, "Packs of 8 only where
# AVX-512 runs". maturin takes the command line's features instead of pyproject's: both are given.
lanes8="${NNADAPT_LANES8:-auto}"
why="NNADAPT_LANES8=$lanes8"
if [ "$lanes8" = auto ]; then
  lanes8=0
  why="this CPU has AVX-512 with the extensions it needs"
  if [ "$(uname -m)" = x86_64 ] && [ -r /proc/cpuinfo ]; then
    flags=" $(grep -m1 '^flags' /proc/cpuinfo | cut -d: -f2 || true) "
    lanes8=1
    for f in avx2 fma avx512f avx512vl avx512dq avx512bw avx512cd avx512ifma avx512vbmi avx512_vbmi2 \
             avx512_vnni avx512_vpopcntdq avx512_bitalg gfni vaes vpclmulqdq; do
      case "$flags" in *" $f "*) ;; *) lanes8=0 ;; esac
    done
  fi
  [ "$lanes8" = 1 ] || echo "setup: packs of 4 runs (this CPU lacks AVX-512 or its extensions for packs of 8; NNADAPT_LANES8=1 builds them anyway)"
fi
case "$lanes8" in
  1) export MATURIN_PEP517_ARGS="${MATURIN_PEP517_ARGS:+$MATURIN_PEP517_ARGS }--features lanes8,pyo3/extension-module"
     echo "setup: packs of 8 runs ($why): the lanes8 feature, a longer first build" ;;
  0) ;;
  *) echo "setup: NNADAPT_LANES8 must be 1, 0 or auto, got '$lanes8'" >&2; exit 2 ;;
esac
echo "setup: building and installing nnadapt[$extras] (the first optimised build of the Rust core takes about 10 minutes on 2 cores)"
.venv/bin/python -m pip install --quiet -e ".[$extras]"
