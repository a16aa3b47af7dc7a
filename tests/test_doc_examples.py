"""Every Python example in the README and docs/ runs as written (the blocks
of one file in order, in one namespace, as a reader would paste them), from
a scratch folder that sees the repository's scenarios/."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK = re.compile(r"^```python\n(.*?)^```$", re.M | re.S)


def blocks(path: Path) -> list[str]:
    return BLOCK.findall(path.read_text())


def test_the_docs_have_python_examples():
    assert sum(len(blocks(p)) for p in DOCS) >= 5


@pytest.mark.parametrize("doc", [p for p in DOCS if blocks(p)], ids=lambda p: p.name)
def test_examples_run_as_written(doc, tmp_path):
    (tmp_path / "scenarios").symlink_to(ROOT / "scenarios")
    code = "\n".join(blocks(doc))
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600,
                       env=dict(os.environ, MPLBACKEND="Agg"))
    assert r.returncode == 0, f"{doc.name}:\n{r.stderr[-3000:]}"
