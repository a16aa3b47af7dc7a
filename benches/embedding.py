"""Latency benchmark of the C ABI (docs/embedding.md), in one run:

    .venv/bin/python benches/embedding.py            # about 70 s
    .venv/bin/python benches/embedding.py --quick    # 5 s

Builds libnnadapt, compiles examples/c/realtime_loop.c, then (1) times
nnadapt_controller_step back to back for every controller kind (3b's
controller tables; warm caches; clock_gettime around each call), and
(2) runs the paper's controller in a 1 kHz loop on an absolute schedule
(clock_nanosleep, SCHED_FIFO when permitted) for 60 s, reporting the step's
latency and the wake-up jitter as p50/p99/p99.9/max. Nothing is asserted:
speed lives in benchmarks."""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import nnadapt

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="0.2 s per kind and a 2-s loop")
    a = ap.parse_args()
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise SystemExit("embedding: no C compiler")
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "nnadapt-capi"], cwd=ROOT, check=True)
    cpu = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                if ln.startswith("model name")), platform.processor())
    print(f"machine: {cpu}, {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as d:
        exe = Path(d) / "realtime_loop"
        subprocess.run([cc, "-O2", "-I", str(ROOT / "include"), str(ROOT / "examples/c/realtime_loop.c"),
                        str(ROOT / "target/release/libnnadapt.a"), "-lm", "-lpthread", "-ldl", "-o", str(exe)], check=True)
        base = nnadapt.load_scenario("3b")
        print("\nnnadapt_controller_step back to back (warm caches):")
        for kind in nnadapt.CONTROLLER_KINDS:
            p = Path(d) / f"{kind}.toml"
            p.write_text((base if kind == "nn_adaptive" else base.with_controller(kind)).to_toml())
            out = subprocess.run([str(exe), str(p), "0.2" if a.quick else "2", "0"], capture_output=True, text=True, check=True).stdout
            print(f"  {kind:<16}" + next(ln for ln in out.splitlines() if ln.startswith("step latency"))[len("step latency"):])
        seconds = "2" if a.quick else "60"
        print(f"\n1 kHz loop for {seconds} s, the paper's controller (3a):")
        out = subprocess.run([str(exe), str(ROOT / "scenarios/paper/3a.toml"), seconds], capture_output=True, text=True, check=True).stdout
        print("  " + out.strip().replace("\n", "\n  "))
    return 0


if __name__ == "__main__":
    sys.exit(main())
