"""The HTML reports as a reader sees them: rendered by a real headless browser (Chromium, which
scripts/test.sh installs from Debian's packages where it can), at a desktop and a narrow window.
Layout sanity: the page never scrolls sideways (wide tables scroll in their own box), every figure
of the page is decoded and drawn inside the window, an animation has frames, and the screenshot
shows a page, not a blank one. A 7-joint comparison (with the arm's animation) and a grid study."""

from __future__ import annotations

import html
import io
import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

from test_cli import nnadapt_cmd
from test_study import study_file

ROOT = Path(__file__).resolve().parents[1]
BROWSER = next((b for b in (shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")) if b), None)
pytestmark = pytest.mark.skipif(BROWSER is None, reason="no headless Chromium on this machine "
                                "(scripts/test.sh installs Debian's chromium when it runs as root with apt-get)")

# The flags a closed network needs (no background connections) and a fresh profile per start.
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--hide-scrollbars",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]

# Measured by the page itself once loaded, written into the DOM that --dump-dom prints.
PROBE = """<script>addEventListener('load', () => {
  const d = document.documentElement, w = d.clientWidth;
  document.body.dataset.check = JSON.stringify({
    scroll_width: d.scrollWidth, width: w,
    images: [...document.images].map(i => { const r = i.getBoundingClientRect();
      return {natural: [i.naturalWidth, i.naturalHeight], left: r.left, right: r.right, height: r.height}; }),
    tables: [...document.querySelectorAll('table')].map(t => ({box: t.parentElement.getBoundingClientRect().right,
      own: t.getBoundingClientRect().right, scrolls: getComputedStyle(t.parentElement).overflowX === 'auto'})),
    figures: document.querySelectorAll('figure').length});
});</script>"""


def render(page: Path, width: int, tmp: Path) -> tuple[dict, Path]:
    """The page's own layout measurements and a screenshot, in a window `width` px wide."""
    probe = tmp / f"{page.stem}_{width}.html"
    probe.write_text(page.read_text().replace("</body>", PROBE + "</body>"))
    shot = tmp / f"{page.stem}_{width}.png"
    common = [BROWSER, *FLAGS, f"--window-size={width},1000"]
    with tempfile.TemporaryDirectory() as profile:
        dom = subprocess.run([*common, f"--user-data-dir={profile}", "--virtual-time-budget=10000", "--dump-dom",
                              probe.as_uri()], capture_output=True, text=True, timeout=120)
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run([*common, f"--user-data-dir={profile}", f"--screenshot={shot}", probe.as_uri()],
                       capture_output=True, timeout=120, check=True)
    m = re.search(r'data-check="([^"]*)"', dom.stdout)
    assert m, f"the page did not finish loading in {BROWSER}: {dom.stderr[-2000:]}"
    return json.loads(html.unescape(m.group(1))), shot


def assert_readable(page: Path, tmp: Path, figures: int) -> None:
    from PIL import Image

    source = page.read_text()
    assert source.count("<figure>") == figures
    for width in (1280, 800):
        got, shot = render(page, width, tmp)
        assert got["scroll_width"] <= got["width"], f"{page.name} at {width} px scrolls sideways: {got['scroll_width']} px"
        assert got["figures"] == figures and len(got["images"]) == figures
        for i, im in enumerate(got["images"]):
            assert min(im["natural"]) > 0, f"{page.name}: figure {i + 1} did not decode"
            assert 0 <= im["left"] and im["right"] <= got["width"] + 0.5 and im["height"] > 50, (page.name, width, i, im)
        for t in got["tables"]:
            # A table wider than the page lies in a box that scrolls, and the box inside the page.
            assert t["own"] <= got["width"] + 0.5 or (t["scrolls"] and t["box"] <= got["width"] + 0.5), (page.name, width, t)
        if page.name == "comparison.html" and width == 800:
            assert any(t["own"] > got["width"] for t in got["tables"])  # the 7-joint table is one such
        img = Image.open(shot).convert("L")
        assert img.size[0] == width
        dark = sum(img.histogram()[:128]) / (img.size[0] * img.size[1])
        assert 0.002 < dark < 0.5, f"{shot.name}: {dark:.3%} dark pixels: a blank or broken page"


def test_a_7_joint_comparison_with_the_arm_in_motion_reads_in_a_browser(tmp_path):
    out = tmp_path / "cmp"
    p = nnadapt_cmd("compare", ROOT / "scenarios/panda/tracking.toml", "--out", out, "--controllers",
                    "nn_adaptive,pd,computed_torque", "--animate", "--set", "sim.horizon=1.0",
                    "--set", "sim.metrics_window=0.5")
    assert p.returncode == 0, p.stderr
    page = out / "comparison.html"
    # The experiment's figure (a panel per joint) and its animation.
    figs = 2
    assert "src='data:image/gif;base64," in page.read_text()
    assert "all 7 joints" in page.read_text() and "j1 … j7: joints 1 to 7" in page.read_text()  # prose counts its joints
    assert_readable(page, tmp_path, figs)
    from PIL import Image

    gif = Image.open(io.BytesIO((out / "panda_tracking/animation.gif").read_bytes()))
    assert gif.n_frames > 10


def test_a_grid_study_reads_in_a_browser(tmp_path):
    extra = ('\n[[vary]]\nkey = "controller.gamma_f"\ngrid = [0.005, 0.01, 0.02]\n'
             '\n[[vary]]\nkey = "controller.gamma_g"\ngrid = [0.0005, 0.001, 0.002]\n')
    # The study's path is the page's title: one word wider than a narrow window, which must break, not widen the page.
    d = tmp_path / "a_folder_whose_name_alone_is_wider_than_a_narrow_window_at_a_title_size"
    d.mkdir()
    p = study_file(d, runs=9, chunk=9, extra=extra)
    r = nnadapt_cmd("study", p, "--out", d / "out", "--workers", "1")
    assert r.returncode == 0, r.stderr
    page = d / "out/study.html"
    assert "figures/grid.png" in (d / "out/study.md").read_text()
    assert_readable(page, d, 3)  # each metric per varied value, the grid's heatmaps, the histograms


def test_the_check_catches_a_page_that_scrolls_sideways(tmp_path):
    # The same measurement on a page made too wide on purpose, and on one with a figure that cannot decode.
    wide = tmp_path / "wide.html"
    wide.write_text("<!doctype html><html><body><div style='width:3000px'>x</div></body></html>")
    got, _ = render(wide, 1280, tmp_path)
    assert got["scroll_width"] > got["width"]
    broken = tmp_path / "broken.html"
    broken.write_text("<!doctype html><html><body><figure><img src='data:image/png;base64,AAAA'></figure></body></html>")
    got, _ = render(broken, 1280, tmp_path)
    assert got["images"][0]["natural"] == [0, 0]

