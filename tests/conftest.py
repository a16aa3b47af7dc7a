import os
import shutil
import signal
import subprocess
from pathlib import Path

import pytest

import nnadapt

# Started in the background (`nohup scripts/test.sh &`), the suite inherits SIGINT ignored, and so would
# every command it starts: the tests that press Ctrl-C on one would see it ignored. Python's own handler
# here means the children it starts begin with SIGINT at its default (exec resets handlers, not SIG_IGN).
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(scope="session")
def paper_results():
    """The six experiments of docs/method.md §5 with the shipped settings (about 0.1 s each)."""
    return {sc.name: nnadapt.simulate(sc) for sc in nnadapt.paper_scenarios()}


@pytest.fixture(scope="module")
def importable(tmp_path_factory):
    """``importable(name, source)``: the module written into a folder put on sys.path (the Dask workers that
    this process starts inherit it), imported; the folder is taken off sys.path after the module's tests."""
    import importlib
    import sys

    folders = []

    def make(name: str, source: str):
        d = tmp_path_factory.mktemp(name)
        (d / f"{name}.py").write_text(source)
        sys.path.insert(0, str(d))
        folders.append(str(d))
        return importlib.import_module(name)

    yield make
    for d in folders:
        sys.path.remove(d)


@pytest.fixture(scope="session")
def capi_dir() -> Path:
    """The folder of the C ABI's libnnadapt.{a,so}, built (or found up to date) by cargo in the release
    profile, or in NNADAPT_CAPI_PROFILE: scripts/test.sh names `release-capi` (the release profile under
    another name, Cargo.toml), whose own folder and lock let it build beside the extension's release build."""
    if shutil.which("cargo") is None:
        pytest.skip("needs cargo")
    profile = os.environ.get("NNADAPT_CAPI_PROFILE", "release")
    root = Path(__file__).resolve().parents[1]
    subprocess.run(["cargo", "build", "--profile", profile, "-q", "-p", "nnadapt-capi"], cwd=root, check=True)
    target = Path(os.environ.get("CARGO_TARGET_DIR", root / "target"))
    return target / ("debug" if profile in ("dev", "test") else profile)
