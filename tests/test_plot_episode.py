"""analysis/plot_episode.py: draws an episode log (.npz) as one PNG, never re-simulating.

Synthetic logs are written by tacman_drake.evaluation.EpisodeLog (append + save), so the test
follows the log schema if it changes.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

from tacman_drake.evaluation import EpisodeLog  # noqa: E402

from scripts import load_script  # noqa: E402

SCRIPT = Path(__file__).resolve().parents[1] / "analysis" / "plot_episode.py"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
T = 40
EPS = 0.5e-3
BOUNDS = 0.6 * np.array([2e-3, 3e-3, 1.5, 0.4e-3])  # α·(e_n, e_s, δ0, d)
SHEAR = 0.3e-3  # m; tangential displacement of the in-contact markers at the end
TRIGGER, RESUME = 20, 26  # recovery: samples 20..25


@pytest.fixture(scope="module")
def plot_episode():
    return load_script(SCRIPT, "plot_episode")


def _grid():
    y, z = np.meshgrid(np.linspace(-9e-3, 9e-3, 7), np.linspace(-9e-3, 9e-3, 7))
    return np.column_stack([np.zeros(49), y.ravel(), z.ravel()])


def write_log(path, *, baseline=False, revolute=False, samples=T):
    """A 2 s episode: grasp (0–4), calibrate (5), execute, one recovery (samples 20–25, f_d at
    its bound), execute, done (39). Markers inside |y|,|z| ≤ 6 mm press 1 mm into the gel; the
    left pad's contact shears along +y, the right pad's along −z, growing to SHEAR."""
    rest = _grid()
    inner = (np.abs(rest[:, 1]) <= 6.1e-3) & (np.abs(rest[:, 2]) <= 6.1e-3)
    log = EpisodeLog()
    for k in range(samples):
        t = 0.05 * (k + 1)
        stage = 0 if k < 5 else 1 if k == 5 else 3 if TRIGGER <= k < RESUME else 4 if k == T - 1 else 2
        shear = SHEAR * max(0.0, (k - 5) / (T - 6))
        dn = np.where(inner, 1e-3, 0.1e-3) * (min(1.0, (k + 1) / 5))
        left, right = rest.copy(), rest.copy()
        left[:, 0] = right[:, 0] = dn
        left[inner, 1] += shear
        right[inner, 2] -= shear
        fd = BOUNDS[3] * (1.05 if k == TRIGGER else 0.5 * (k % 6) / 5)
        constraints = [dn.max(), shear, shear / dn.max(), fd, EPS if k >= 5 else 0.0, 2 * inner.sum()]
        X = np.eye(4)
        X[0, 3] = 0.01 * k
        log.append(t=t, q_object=(0.3 if not revolute else 1.2) * k / (T - 1),
                   stage=-1 if baseline else stage, cycles=-1 if baseline else int(k >= RESUME),
                   constraints=np.full(6, np.nan) if baseline else constraints,
                   X_WG_command=X, X_WG_measured=X, markers_left=left, markers_right=right,
                   grasp_force=20.0 * min(1.0, (k + 1) / 5))
    meta = {"scenario": "synthetic_door" if revolute else "synthetic_drawer",
            "method": "preplanned" if baseline else "tacman", "success": True,
            "progress": 1.2 if revolute else 0.3,
            "target": 1.0472 if revolute else 0.25, "joint_type": "revolute" if revolute else "prismatic",
            "time_to_success_s": 1.7, "cycles": None if baseline else 1, "termination": "success"}
    log.save(path, markers_rest=rest, bounds=BOUNDS, meta=meta)
    return path


def check_png(path, min_bytes=10_000):
    data = Path(path).read_bytes()
    assert data[:8] == PNG_MAGIC
    assert len(data) > min_bytes
    return len(data)


def run_script(*args):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True,
                          text=True, env=env, timeout=120)


def test_plots_tacman_log(plot_episode, tmp_path):
    log = write_log(tmp_path / "run.npz")
    out = tmp_path / "plots" / "run.png"
    assert plot_episode.main([str(log), "-o", str(out)]) == 0
    size = check_png(out)
    assert size < 400_000
    assert sorted(p.name for p in out.parent.iterdir()) == ["run.png"]  # no temporary file left


def test_plots_baseline_log(plot_episode, tmp_path):
    log = write_log(tmp_path / "base.npz", baseline=True, revolute=True)
    out = tmp_path / "base.png"
    assert plot_episode.main([str(log), "-o", str(out), "--moments", "3", "--scale", "10"]) == 0
    check_png(out)


def test_default_output_and_other_moment_counts(plot_episode, tmp_path):
    log = write_log(tmp_path / "run.npz", revolute=True)
    assert plot_episode.main([str(log), "--moments", "1", "--dpi", "60"]) == 0
    check_png(tmp_path / "run.png", min_bytes=1000)
    out = tmp_path / "six.png"
    assert plot_episode.main([str(log), "-o", str(out), "--moments", "6", "--dpi", "60"]) == 0
    check_png(out, min_bytes=1000)


def test_overwrites_existing_png(plot_episode, tmp_path):
    log = write_log(tmp_path / "run.npz")
    out = tmp_path / "run.png"
    out.write_bytes(b"old")
    assert plot_episode.main([str(log), "-o", str(out), "--dpi", "60"]) == 0
    check_png(out, min_bytes=1000)


def test_moments_show_the_recovery(plot_episode, tmp_path):
    log = plot_episode.load_log(write_log(tmp_path / "run.npz"))
    (rec,) = plot_episode.recoveries(log)
    assert (rec["trigger"], rec["resume"], rec["cause"]) == (TRIGGER, RESUME, "f_d")
    moments = plot_episode.choose_moments(log, 4)
    assert [i for i, _ in moments] == [6, TRIGGER, RESUME, T - 1]
    assert "recovery 1 triggered" in moments[1][1]
    # without a recovery (baseline), the moments are spread evenly over the active part
    base = plot_episode.load_log(write_log(tmp_path / "base.npz", baseline=True))
    idx = [i for i, _ in plot_episode.choose_moments(base, 4)]
    assert idx[0] == 4 and idx[-1] == T - 1 and len(set(np.diff(idx))) <= 2


def test_contact_threshold(plot_episode, tmp_path):
    log = plot_episode.load_log(write_log(tmp_path / "run.npz"))
    assert plot_episode.epsilon_at(log, 10) == pytest.approx(EPS)
    assert plot_episode.epsilon_at(log, 0) == pytest.approx(0.25e-3)  # ε not yet calibrated
    base = plot_episode.load_log(write_log(tmp_path / "base.npz", baseline=True))
    assert plot_episode.epsilon_at(base, 10) == pytest.approx(0.25e-3)


def test_missing_key_names_it(plot_episode, tmp_path):
    src = np.load(write_log(tmp_path / "run.npz"))
    bad = tmp_path / "bad.npz"
    np.savez(bad, **{k: src[k] for k in src.files if k not in ("constraints", "bounds")})
    with pytest.raises(SystemExit) as e:
        plot_episode.main([str(bad), "-o", str(tmp_path / "bad.png")])
    assert "constraints" in str(e.value.code) and "bounds" in str(e.value.code)
    r = run_script(bad, "-o", tmp_path / "bad.png")
    assert r.returncode != 0
    assert "missing key(s) constraints, bounds" in r.stderr
    assert not (tmp_path / "bad.png").exists()


def test_missing_file(tmp_path):
    r = run_script(tmp_path / "nope.npz", "-o", tmp_path / "nope.png")
    assert r.returncode != 0
    assert "no such file" in r.stderr
    assert not (tmp_path / "nope.png").exists()


def test_not_an_npz_and_empty_log(plot_episode, tmp_path):
    junk = tmp_path / "junk.npz"
    junk.write_text("not a zip")
    with pytest.raises(SystemExit) as e:
        plot_episode.main([str(junk)])
    assert "not an episode log" in str(e.value.code)
    empty = write_log(tmp_path / "empty.npz", samples=0)
    with pytest.raises(SystemExit) as e:
        plot_episode.main([str(empty)])
    assert "empty episode log" in str(e.value.code)



