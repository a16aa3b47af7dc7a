"""docs/contributing.md's worked example, applied to a scratch copy of the
repository exactly as written (its `file:` and `insert:` code blocks), then
built and tested: adding a controller is one file plus one registry line,
and the registry generates the rest."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"^```rust (file|insert):(\S+)(?: after \"([^\n]*)\")?\n(.*?)^```$", re.M | re.S)


def steps() -> list[tuple[str, str, str | None, str]]:
    text = (ROOT / "docs" / "contributing.md").read_text()
    return [(kind, path, anchor.replace('\\"', '"') if anchor else None, body) for kind, path, anchor, body in BLOCK.findall(text)]


def test_the_worked_example_has_its_steps():
    kinds = [(k, p) for k, p, _, _ in steps()]
    assert ("file", "crates/nnadapt-core/src/control/pid.rs") in kinds
    assert ("insert", "crates/nnadapt-sim/src/registry.rs") in kinds
    assert ("insert", "crates/nnadapt-core/src/control/mod.rs") in kinds
    assert ("file", "crates/nnadapt-sim/tests/pid.rs") in kinds
    # Nothing else lists the kinds: the only file besides the new ones that changes is the registry (and the mod line).
    assert {p for k, p, _, _ in steps() if k == "insert"} == {"crates/nnadapt-sim/src/registry.rs", "crates/nnadapt-core/src/control/mod.rs"}


@pytest.mark.skipif(shutil.which("cargo") is None, reason="needs cargo")
def test_adding_a_controller_as_documented_builds_and_runs(tmp_path):
    work = tmp_path / "repo"
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, check=True, capture_output=True, text=True).stdout.split()
    for f in files:
        if f.startswith(("Cargo", "crates/", "include/", "scenarios/")) and (ROOT / f).is_file():
            (work / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, work / f)
    for kind, path, anchor, body in steps():
        target = work / path
        if kind == "file":
            target.write_text(body)
            continue
        lines = target.read_text().splitlines(keepends=True)
        at = next(i for i, line in enumerate(lines) if anchor in line)
        lines.insert(at + 1, body)
        target.write_text("".join(lines))
    env = dict(os.environ, CARGO_TARGET_DIR=str(ROOT / "target"))  # the dependencies are already built there
    r = subprocess.run(["cargo", "test", "-q", "-p", "nnadapt-sim", "--test", "pid"], cwd=work, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "1 passed" in r.stdout
