"""The --html replay: titled with the episode, the markers and contact forces recorded into the
animation, and — in headless Chromium with software WebGL — a scene framed to fill the window.

The browser test needs Debian's chromium (``make browser``); without /usr/bin/chromium it skips,
unless TACMAN_REQUIRE_BROWSER=1 (as .ci/run sets), when it fails.
"""

import base64
import os
import re
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from tacman_drake.catalog import load_scenario
from tacman_drake.evaluation import run_episode
from tacman_drake.replay import CONTACT_PREFIX, MARKER_PREFIX, replay_title

CHROMIUM = Path(os.environ.get("TACMAN_TEST_CHROMIUM", "/usr/bin/chromium"))  # or another build
WINDOW = (960, 600)
# Chromium's flags on these machines (no network but the loopback, no GPU, root): software WebGL
# through SwiftShader, and no background connections or first-run work.
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--hide-scrollbars"]


@pytest.fixture(scope="module")
def replay(tmp_path_factory):
    """A 1 s drawer episode with its replay: (record, html text, html path, scenario)."""
    path = tmp_path_factory.mktemp("replay") / "drawer.html"
    scenario = load_scenario("drawer")
    record = run_episode(scenario, "tacman", simulation_time=1.0, html_path=path)
    return record, path.read_text(), path, scenario


def _commands(page: str) -> list[bytes]:
    """The msgpack commands the page replays (base64 data: URLs), raw."""
    return [base64.b64decode(b) for b in
            re.findall(r'fetch\("data:application/octet-binary;base64,([^"]+)"', page)]


def test_title_names_the_episode(replay):
    record, page, _, _ = replay
    title = re.search(r"<title>(.*?)</title>", page, re.DOTALL).group(1)
    assert "Drake MeshCat" not in title
    assert title == replay_title(record).replace("&", "&amp;")
    for word in ("drawer", "tacman", record["termination"]):
        assert word in title


def test_markers_and_contact_forces_are_animated(replay):
    _, page, _, scenario = replay
    animations = [c for c in _commands(page) if b"set_animation" in c]
    assert len(animations) == 1
    anim = animations[0]
    n = len(scenario.gel.marker_positions())
    for side in ("left", "right"):
        for k in (0, n - 1):
            assert f"{MARKER_PREFIX}/{side}/m{k}".encode() in anim
    assert b"material.color" in anim  # ΔN colours animated, not only positions
    for side in ("left", "right"):  # the ContactVisualizer's arrows on both pads, recorded
        assert f"/drake/{CONTACT_PREFIX}/hydroelastic/{side}_pad+handle/force_C_W".encode() in anim
    assert b"/drake/visualizer/gripper/" in anim  # and the bodies, as before


def _render(html: Path, png: Path) -> np.ndarray:
    """A headless-Chromium screenshot of ``html`` (file://), RGB floats in [0, 1].

    ``--timeout`` (ms of real time before the shot; ~6 s per shot here): ``--virtual-time-budget``
    sometimes never returned with this page's animation loop (Chromium 156). One retry."""
    import matplotlib.image

    for attempt in range(2):
        png.unlink(missing_ok=True)
        with tempfile.TemporaryDirectory() as profile:
            try:
                subprocess.run([str(CHROMIUM), *CHROMIUM_FLAGS, f"--user-data-dir={profile}",
                                f"--window-size={WINDOW[0]},{WINDOW[1]}", "--timeout=5000",
                                f"--screenshot={png}", html.resolve().as_uri()],
                               check=False, timeout=60, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            except subprocess.TimeoutExpired:
                continue
        if png.exists():
            return matplotlib.image.imread(png)[..., :3]
    pytest.fail(f"chromium wrote no screenshot of {html.name} (twice)")


def scene_coverage(shot: np.ndarray, empty: np.ndarray, tol: float = 0.06) -> tuple[float, float, float]:
    """(fraction of pixels, bounding-box width and height fractions) where ``shot`` differs from
    the empty scene ``empty`` (the same page and camera: background gradient, grid, controls)."""
    differs = np.abs(shot - empty).max(axis=2) > tol
    if not differs.any():
        return 0.0, 0.0, 0.0
    rows, cols = np.nonzero(differs.any(axis=1))[0], np.nonzero(differs.any(axis=0))[0]
    return (float(differs.mean()), (cols[-1] - cols[0] + 1) / differs.shape[1],
            (rows[-1] - rows[0] + 1) / differs.shape[0])


def _empty_page(page: str, path: Path) -> Path:
    """The replay's page with nothing in the scene: only its camera commands kept."""
    kept = []

    def keep(m):
        raw = base64.b64decode(m.group(1))
        if b"/Cameras/" in raw or b"set_target" in raw:
            kept.append(raw)
            return m.group(0)
        return ""

    empty, n = re.subn(r'fetch\("data:application/octet-binary;base64,([^"]+)"\)[^;]*;', keep, page)
    assert n > 3 and len(kept) == 3, "the camera: a transform, a position, a target"
    path.write_text(empty)
    return path


def test_replay_renders_a_framed_scene_in_chromium(replay, tmp_path):
    if not CHROMIUM.exists():
        if os.environ.get("TACMAN_REQUIRE_BROWSER") == "1":
            pytest.fail(f"{CHROMIUM} is missing and TACMAN_REQUIRE_BROWSER=1: run `make browser`")
        pytest.skip(f"{CHROMIUM} is missing (Debian's chromium: `make browser`)")
    _, page, html, _ = replay
    shot = _render(html, tmp_path / "replay.png")
    empty = _render(_empty_page(page, tmp_path / "empty.html"), tmp_path / "empty.png")
    assert shot.shape[:2] == (WINDOW[1], WINDOW[0])
    fraction, width, height = scene_coverage(shot, empty)
    # The scene is drawn (WebGL ran) and framed on the gripper and handle: measured 29 % of the
    # pixels over 100 % × 59 % of the window; the unframed replay (Meshcat's default camera) showed
    # 0.9 % over 20 % × 10 %.
    assert fraction > 0.15, f"only {fraction:.1%} of the pixels show the scene"
    assert width > 0.6 and height > 0.4, f"the scene spans {width:.0%} × {height:.0%} of the window"
    # The marker panels: viridis colours (purple ΔN = 0 rim markers, green-yellow pressed ones).
    r, g, b = shot[..., 0], shot[..., 1], shot[..., 2]
    purple = (b > 0.3) & (r > 0.2) & (g < 0.15)
    green = (g > 0.6) & (g > r + 0.1) & (g > b + 0.1)
    assert purple.sum() > 50 and green.sum() > 50, (int(purple.sum()), int(green.sum()))
