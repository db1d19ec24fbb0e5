"""The arm's joint reference, held or interpolated over the differential-IK period: what the pads'
shear joints and the contact do in between (``arm.command_interpolation``).

With ``hold`` (the default) the ArmPoseCommander's integrated joint positions are held for each
10 ms period, so the arm's stiff PD sees its reference jump ahead by v·period every update; with
``linear`` the reference is the first-order hold between updates. For each case (object, method)
this runs the episode both ways to success and reads, after every simulator step, the finger's
position in its pad's frame P (the pad's shear-joint deflection: what the rigid pad's markers
show as shear) and the handle's in P (along the pad normal: the contact's penetration; in the
pad plane: slip). Over the pull (from the grasp's settling + 0.1 s to the end) each signal's
jitter is the RMS of its residual about a 0.1 s moving mean (a trend moves it, ringing does not),
in µm, with the residual's dominant frequency: a band-pass, which passes 33 Hz ringing whole
(+8 %) and slower motion only in part (a third of it at 5 Hz; the start and stop of Tac-Man's
cycles read as jitter either way). Slip at the end is split into its component
along world z (for the vertical-bar doors: along the bar) and across, with the shear joint's
deflection along world z then (what the contact carries along the bar, over k_s), and how far
the method's commanded grasp frame sank from the grasp to the end (``command_sink_mm``). Prints one line
per run and one line of strict JSON, writes the JSON to --out and a figure to --figure.

Usage:
  python diagrams/arm_command_jitter.py [--cases drawer:servo,revolute_1:servo,revolute_1:tacman]
      [--out docs/results/arm_command_jitter.json] [--figure docs/figures/arm_command_jitter.png]
"""

import argparse
import sys
from pathlib import Path

import numpy as np

from tacman_drake import io
from tacman_drake.catalog import load_scenario
from tacman_drake.evaluation import run_episode
from tacman_drake.gripper import reference_pad_body_name
from tacman_drake.methods import parse_cases

INTERPOLATIONS = ("hold", "linear")
DEFAULT_CASES = "drawer:servo,revolute_1:servo,revolute_1:tacman"
WINDOW_S = 0.1
"""The moving mean the jitter is taken about, s (ten differential-IK periods)."""
PULL_AFTER_S = 0.1
"""The pull's signals are read from this long after the grasp settled, s."""


def jitter(t: np.ndarray, x: np.ndarray, window: float = WINDOW_S) -> tuple[float, float]:
    """(RMS of x about its centred moving mean over ``window`` s, the residual's dominant
    frequency in Hz) for samples x(t) at a uniform step (the plant's); x may be (n,) or (n, k)
    (the RMS is of the residual vectors' norms)."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    x = x.reshape(len(t), -1)
    dt = float(np.median(np.diff(t)))
    w = max(1, int(round(window / dt)))
    if len(t) < 3 * w:
        raise ValueError(f"{len(t)} samples are too few for a {window} s window at {dt} s")
    kernel = np.ones(w) / w
    mean = np.stack([np.convolve(col, kernel, mode="same") for col in x.T], axis=1)
    r = (x - mean)[w:-w]  # the ends, where the window runs off the data, are left out
    rms = float(np.sqrt(np.mean(np.sum(r * r, axis=1))))
    spectrum = np.abs(np.fft.rfft(r - r.mean(axis=0), axis=0)).sum(axis=1)
    f = np.fft.rfftfreq(len(r), dt)
    return rms, float(f[1:][np.argmax(spectrum[1:])])


def trace(scenario, method: str) -> dict:
    """Runs one episode to success; the per-step pad signals and the record."""
    sides = ("left", "right")
    rows = []
    bodies = {}

    def step(t, view):
        plant, context = view.plant, view.plant_context
        if not bodies:
            g, o = view.info.gripper, view.info.object_instance
            bodies.update(handle=plant.GetBodyByName("handle", o), **{
                side: (plant.GetBodyByName(reference_pad_body_name(scenario.gel, side), g),
                       plant.GetBodyByName(f"{side}_finger", g)) for side in sides})
        X_WH = plant.EvalBodyPoseInWorld(context, bodies["handle"])
        row = [t]
        for side in sides:
            pad, finger = bodies[side]
            X_PW = plant.EvalBodyPoseInWorld(context, pad).inverse()
            p_PH = X_PW @ X_WH.translation()  # the handle's origin in P
            p_PF = X_PW @ plant.EvalBodyPoseInWorld(context, finger).translation()  # the finger's
            R_WP = X_PW.rotation().inverse().matrix()
            row += [*p_PH, *p_PF, *R_WP[2]]  # (R_WP's last row maps a vector in P to its world z)
        X_WG_command = view.controller.GetOutputPort("X_WG_command").Eval(view.controller_context)
        rows.append(row + [X_WG_command.translation()[2]])  # the commanded grasp frame's height

    record = run_episode(scenario, method, stop_on_success=True, step_monitor=step)
    a = np.asarray(rows, dtype=float)
    a = a[np.r_[np.diff(a[:, 0]) > 1e-9, True]]  # one row per instant (the monitor's last view of it)
    h = scenario.plant_config.time_step  # the plant's state changes only at its steps: keep those
    a = a[np.abs(a[:, 0] / h - np.round(a[:, 0] / h)) < 1e-6]
    return {"a": a, "record": record,
            "t_settled": scenario.grasp.ramp_time + scenario.grasp.settle_time}


def summary(res: dict) -> dict:
    """Jitter (µm) and slip of one run (:func:`trace`)."""
    a, r = res["a"], res["record"]
    t = a[:, 0]
    pull = t >= res["t_settled"] + PULL_AFTER_S
    settled = int(np.searchsorted(t, res["t_settled"]))
    out = {"success": r["success"], "time_to_success_s": r["time_to_success_s"],
           "sim_time_s": r["sim_time_s"], "max_slip_mm": r["max_slip_mm"],
           "command_sink_mm": round(float(a[settled, -1] - a[-1, -1]) * 1e3, 3), "pads": {}}
    for k, side in enumerate(("left", "right")):
        c = 1 + 9 * k
        p_PH, p_PF, z_P = a[:, c:c + 3], a[:, c + 3:c + 6], a[:, c + 6:c + 9]
        shear, f_shear = jitter(t[pull], p_PF[pull, 1:])
        normal, f_normal = jitter(t[pull], p_PH[pull, 0])
        d = p_PH[-1] - p_PH[settled]  # the handle's displacement in P since the grasp settled
        d[0] = 0.0  # (along the normal it is penetration, not slip)
        vertical = float(z_P[-1] @ d)
        sheared = p_PF[-1] - p_PF[settled]  # the shear joint's deflection since the grasp settled
        sheared[0] = 0.0
        out["pads"][side] = {
            "shear_joint_jitter_um": round(shear * 1e6, 2), "shear_joint_jitter_hz": round(f_shear, 1),
            "normal_jitter_um": round(normal * 1e6, 2), "normal_jitter_hz": round(f_normal, 1),
            "slip_end_mm": round(float(np.linalg.norm(d)) * 1e3, 3),
            "slip_end_vertical_mm": round(abs(vertical) * 1e3, 3),
            "slip_end_across_mm": round(float(np.sqrt(max(d @ d - vertical ** 2, 0.0))) * 1e3, 3),
            "shear_joint_end_vertical_um": round(abs(float(z_P[-1] @ sheared)) * 1e6, 1)}
    return out


def figure(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(results)
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.2))
    first = labels[0].rsplit(", ", 1)[0]
    for interp, color in zip(INTERPOLATIONS, ("C3", "C0")):
        res = results[f"{first}, {interp}"]
        arr, t0 = res["a"], res["t_settled"] + PULL_AFTER_S + 0.5
        m = (arr[:, 0] >= t0) & (arr[:, 0] <= t0 + 0.1)
        y = (arr[m, 6] - arr[m, 6].mean()) * 1e6  # the left finger's offset in P along P z
        a.plot((arr[m, 0] - t0) * 1e3, y, ".-", color=color, label=interp)
    a.set(xlabel="time into the window (ms)", ylabel="left shear joint, about its mean (µm)",
          title=f"{first}: 0.1 s of the pull")
    a.legend()
    x = np.arange(len(labels))
    shear = [results[k]["summary"]["pads"]["left"]["shear_joint_jitter_um"] for k in labels]
    slip = [results[k]["summary"]["max_slip_mm"] * 1e3 for k in labels]
    b.bar(x - 0.2, shear, 0.4, label="shear-joint jitter, left pad (µm RMS)")
    b.bar(x + 0.2, slip, 0.4, label="max slip (µm)")
    b.set_xticks(x, [k.replace(", ", " ").replace(" ", "\n") for k in labels], fontsize=8)
    b.set_yscale("log")
    b.legend(fontsize=8)
    fig.tight_layout()
    io.save_png_atomic(fig, path, 110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", default=DEFAULT_CASES, help="NAME:METHOD,... (default: %(default)s)")
    parser.add_argument("--out", type=Path, default=Path("docs/results/arm_command_jitter.json"))
    parser.add_argument("--figure", type=Path, default=Path("docs/figures/arm_command_jitter.png"))
    args = parser.parse_args(argv)
    try:
        cases = parse_cases(args.cases)
    except ValueError as e:
        print(e, file=sys.stderr)
        return 2
    results, out = {}, {"window_s": WINDOW_S, "cases": {}}
    for name, method in cases:
        for interp in INTERPOLATIONS:
            label = f"{name} {method}, {interp}"
            res = trace(load_scenario(name, overlays={"arm.command_interpolation": interp}), method)
            res["summary"] = s = summary(res)
            results[label] = res
            out["cases"][label] = s
            left = s["pads"]["left"]
            print(f"{label}: {s['time_to_success_s']} s, slip {s['max_slip_mm']} mm; left pad: shear joint "
                  f"{left['shear_joint_jitter_um']} µm at {left['shear_joint_jitter_hz']} Hz, normal "
                  f"{left['normal_jitter_um']} µm; slip at the end {left['slip_end_vertical_mm']} mm "
                  f"vertical, {left['slip_end_across_mm']} mm across, shear joint "
                  f"{left['shear_joint_end_vertical_um']} µm vertical; command sank "
                  f"{s['command_sink_mm']} mm", flush=True)
    out["git_commit"] = next(iter(results.values()))["record"]["git_commit"]
    io.write_text_atomic(args.out, io.json_line(out) + "\n")
    figure(results, args.figure)
    print(io.json_line(out, compact=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
