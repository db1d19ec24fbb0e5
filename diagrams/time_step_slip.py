"""The handle's slip against the plant's time step: how much of it the contact does and how much
the discrete plant's position update does.

MultibodyPlant's discrete step (SAP) solves the contact at the configuration q_n for the new
velocities v_n+1 and then moves every tree on by q_n+1 = q_n + h·N(q_n)·v_n+1. A sticking contact
is held at zero relative velocity *at q_n*; the pad's tree (the arm's seven joints) and the
handle's (the door's hinge) then follow their own joint-space steps, which agree to first order
in h and not to second, and nothing pulls the pad back afterwards (friction in SAP acts on
velocities, not on positions). So the pad creeps over the handle at a rate proportional to h
without any force along the creep: slip that the simulated markers cannot see (the gel does not
shear) and that no real contact would make.

For each case (object, method) and each plant time step h this runs the episode to success and
keeps its record's ``max_slip_mm`` and time to success. At every plant step of the pull (from the
grasp's settling + 0.1 s) it also evaluates, with the step's velocities v_n+1, the handle's
velocity relative to the left pad at the contact surface's centroid in the pad's plane twice: at
the configuration the step was solved at (q_n, and the centroid of the contact surface that step
solved: the plant's output ports are sampled) and at the updated one
(q_n+1, same point). The first is the contact's own slip rate, what SAP's friction sees; the second
differs from it by the position update's drift. That drift is predicted from the two trees'
bias accelerations (J̇·v, with the step's velocities at q_n: what each tree's point does when its
joints keep their speeds): the pad's point and the handle's part by ½·h²·Δa each step, a creep of
½·h·|Δa| in the pad's plane (``bias_drift_rate_mm_s``, the median; ``predicted_drift_mm``, the
steps' ½·h²·Δa summed as vectors in the pad's plane over the pull: what the drift alone would
slip); the arm joint turning fastest is recorded
with its median speed. The slip extrapolated to h → 0 is Richardson's
2·s(h/2) − s(h) from the two smallest steps. Prints one line per run and one line of strict JSON,
writes the JSON to --out and a figure to --figure.

Usage:
  python diagrams/time_step_slip.py [--cases revolute_1:servo,revolute_1:tacman,pb5_3:servo,drawer:servo]
      [--time_steps 0.003,0.0015,0.00075] [--set PATH=VALUE ...]
      [--out docs/results/time_step_slip.json] [--figure docs/figures/time_step_slip.png]
  python diagrams/time_step_slip.py --replot docs/results/time_step_slip.json [--figure PNG]
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from tacman_drake import io
from tacman_drake.catalog import load_scenario
from tacman_drake.evaluation import run_episode
from tacman_drake.gripper import reference_pad_body_name
from tacman_drake.methods import parse_cases
from tacman_drake.overlay import single_values
from pydrake.multibody.tree import JacobianWrtVariable

DEFAULT_CASES = "revolute_1:servo,revolute_1:tacman,pb5_3:servo,drawer:servo"
DEFAULT_TIME_STEPS = "0.003,0.0015,0.00075"
PULL_AFTER_S = 0.1
"""The pull's contact velocities are read from this long after the grasp settled, s."""


def parse_time_steps(text: str) -> list[float]:
    """``H,H,...`` in s → the steps, largest first; ValueError names a bad entry."""
    steps = []
    for item in (part.strip() for part in text.split(",")):
        try:
            h = float(item)
        except ValueError:
            raise ValueError(f"--time_steps entry {item!r} is not a number of seconds") from None
        if not (np.isfinite(h) and h > 0):
            raise ValueError(f"--time_steps entry {item!r} must be a positive time step, s")
        steps.append(h)
    if len(steps) < 2 or len(set(steps)) != len(steps):
        raise ValueError("--time_steps needs at least two different steps")
    return sorted(steps, reverse=True)


def richardson(h: list[float], slip: list[float]) -> float:
    """The slip at h → 0 from the two smallest steps, for an error linear in h:
    s0 = (h1·s2 − h2·s1)/(h1 − h2) with h2 < h1 (= 2·s(h/2) − s(h) for halved steps)."""
    (h1, s1), (h2, s2) = sorted(zip(h, slip), reverse=True)[-2:]
    return (h1 * s2 - h2 * s1) / (h1 - h2)


class ContactRates:
    """A step monitor: at every plant step of the pull, the handle's velocity relative to the left
    pad at the contact's centroid, in the pad's plane (m/s), with the step's velocities at the
    configuration before the step (``solved``) and after it (``updated``)."""

    def __init__(self, scenario):
        self.scenario, self.h = scenario, scenario.plant_config.time_step
        self.t_pull = scenario.grasp.ramp_time + scenario.grasp.settle_time + PULL_AFTER_S
        self.solved, self.updated, self.bias, self.joint_speeds = [], [], [], []
        self.previous = None  # (t, q) at the last plant step
        self.bodies = None

    def _relative(self, plant, context, p_W) -> np.ndarray:
        pad, handle = self.bodies
        X_WP = plant.EvalBodyPoseInWorld(context, pad)
        v = []
        for body in (handle, pad):
            X = plant.EvalBodyPoseInWorld(context, body)
            V = plant.EvalBodySpatialVelocityInWorld(context, body)
            v.append(V.translational() + np.cross(V.rotational(), p_W - X.translation()))
        return (X_WP.rotation().inverse() @ (v[0] - v[1]))[1:]  # P's y, z: the pad's plane

    def _bias(self, plant, context, p_W) -> np.ndarray:
        """The handle's bias acceleration J̇·v at p_W less the pad's, in the pad's plane (m/s²)."""
        W = plant.world_frame()
        pad, handle = self.bodies
        a = []
        for body in (handle, pad):
            p_B = plant.EvalBodyPoseInWorld(context, body).inverse() @ p_W
            a.append(plant.CalcBiasTranslationalAcceleration(
                context, JacobianWrtVariable.kV, body.body_frame(), p_B, W, W).ravel())
        R_PW = plant.EvalBodyPoseInWorld(context, pad).rotation().inverse()
        return (R_PW @ (a[0] - a[1]))[1:]

    def _centroid(self, plant, context):
        results = plant.get_contact_results_output_port().Eval(context)
        for i in range(results.num_hydroelastic_contacts()):
            surface = results.hydroelastic_contact_info(i).contact_surface()
            ids = {surface.id_M(), surface.id_N()}
            if ids & self.pad_geometries and ids & self.handle_geometries:
                return surface.centroid()
        return None

    def __call__(self, t, view):
        plant, context = view.plant, view.plant_context
        if abs(t / self.h - round(t / self.h)) > 1e-6:
            return  # the plant's state changes only at its steps
        if self.bodies is None:
            g, o = view.info.gripper, view.info.object_instance
            self.bodies = (plant.GetBodyByName(reference_pad_body_name(self.scenario.gel, "left"), g),
                           plant.GetBodyByName("handle", o))
            self.pad_geometries = set(plant.GetCollisionGeometriesForBody(self.bodies[0]))
            self.handle_geometries = set(plant.GetCollisionGeometriesForBody(self.bodies[1]))
            self.scratch = plant.CreateDefaultContext()
            self.arm_joints = [plant.GetJointByName(f"joint_{i}") for i in range(1, 8)]
        # The contact results after a step are the ones that step solved, at q_n (the plant's
        # output ports are sampled): their centroid is the contact point at the solved configuration.
        prev = self.previous
        p_W = None
        if prev is not None and t >= self.t_pull and abs(t - prev[0] - self.h) < 1e-9:
            p_W = self._centroid(plant, context)
        if p_W is not None:
            plant.SetPositions(self.scratch, prev[1])
            plant.SetVelocities(self.scratch, plant.GetVelocities(context))
            self.solved.append(self._relative(plant, self.scratch, p_W))
            self.updated.append(self._relative(plant, context, p_W))
            self.bias.append(self._bias(plant, self.scratch, p_W))
            self.joint_speeds.append([j.GetOneVelocity(context) for j in self.arm_joints])
        self.previous = (t, plant.GetPositions(context).copy())

    def summary(self) -> dict:
        solved, updated = np.asarray(self.solved), np.asarray(self.updated)
        if len(solved) == 0:  # e.g. a pad without a hydroelastic surface (the distributed pad's cells)
            return {"steps": 0, "bias_drift_rate_mm_s": None, "predicted_drift_mm": None,
                    "fastest_arm_joint": None, "fastest_arm_joint_speed_rad_s": None,
                    "solved_slip_rate_mm_s": None, "updated_slip_rate_mm_s": None}
        bias = np.asarray(self.bias)
        drift = 0.5 * self.h * np.linalg.norm(bias, axis=1)
        speeds = np.median(np.abs(np.asarray(self.joint_speeds)), axis=0)
        fastest = int(np.argmax(speeds))
        return {"steps": len(solved),
                "bias_drift_rate_mm_s": round(float(np.median(drift)) * 1e3, 4),
                # the drift's own displacement: its steps ½·h²·Δa summed as vectors in the pad's
                # plane (ringing's back-and-forth cancels there, as it does in the slip)
                "predicted_drift_mm": round(float(np.linalg.norm(
                    0.5 * self.h ** 2 * np.sum(bias, axis=0))) * 1e3, 4),
                "fastest_arm_joint": self.arm_joints[fastest].name(),
                "fastest_arm_joint_speed_rad_s": round(float(speeds[fastest]), 3),
                "solved_slip_rate_mm_s": round(float(np.median(np.linalg.norm(solved, axis=1))) * 1e3, 4),
                "updated_slip_rate_mm_s": round(float(np.median(np.linalg.norm(updated, axis=1))) * 1e3, 4)}


def run_case(name: str, method: str, h: float, overlays: dict) -> dict:
    scenario = load_scenario(name, overlays={**overlays, "plant_config.time_step": h})
    rates = ContactRates(scenario)
    r = run_episode(scenario, method, stop_on_success=True, step_monitor=rates)
    return {"time_step_s": h, "success": r["success"], "time_to_success_s": r["time_to_success_s"],
            "max_slip_mm": r["max_slip_mm"], "wall_time_s": r["wall_time_s"], **rates.summary(),
            "git_commit": r["git_commit"]}


def figure(out: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.2))
    labels = list(out["cases"])
    for k, label in enumerate(labels):
        c = out["cases"][label]
        h = [r["time_step_s"] * 1e3 for r in c["runs"]]
        s = [r["max_slip_mm"] for r in c["runs"]]
        ok = [r["success"] for r in c["runs"]]
        if c["slip_h0_mm"] is not None:
            a.plot([0.0, *h[::-1]], [c["slip_h0_mm"], *s[::-1]], "--", color=f"C{k}", alpha=0.5)
        h_ok, s_ok = [x for x, y in zip(h, ok) if y], [v for v, y in zip(s, ok) if y]
        a.plot(h_ok, s_ok, "-", color=f"C{k}", alpha=0.5)
        a.plot(h_ok, s_ok, "o", color=f"C{k}", label=label)
        if not all(ok):
            a.plot([x for x, y in zip(h, ok) if not y], [v for v, y in zip(s, ok) if not y], "x",
                   color=f"C{k}", ms=9, label=f"{label}: failed (slip when it ended)")
    overlays = ", ".join(f"{k}={v}" for k, v in out["overlays"].items()) or "the default scenario"
    a.set(xlabel="plant time step h (ms)", ylabel="max slip (mm)", xlim=(0, None), ylim=(0, None),
          title=f"slip against h, {overlays} (dashed: Richardson's h → 0)")
    a.legend(fontsize=8)
    x = np.arange(len(labels))
    first = [out["cases"][k]["runs"][0] for k in labels]
    bars = [("solved_slip_rate_mm_s", "slip rate at the solved configuration q_n (the contact's own)"),
            ("updated_slip_rate_mm_s", "slip rate at the updated configuration q_n+1"),
            ("bias_drift_rate_mm_s", "drift predicted from the bias accelerations, ½·h·|Δa|")]
    for j, (key, label) in enumerate(bars):
        values = [r.get(key) for r in first]
        if all(v is None for v in values):
            continue  # (a record from before the field)
        b.bar(x + (j - 1) * 0.27, [np.nan if v is None else v for v in values], 0.27, label=label,
              color=f"C{j}")
    for k, r in enumerate(first):
        if not r["success"]:
            b.text(k, 1.5e-4, "failed", ha="center", fontsize=8)
    b.set_xticks(x, [k.replace(" ", "\n") for k in labels], fontsize=8)
    b.set(ylabel="median rate in the pad's plane (mm/s)", yscale="log", ylim=(1e-4, 10.0),
          title=f"left pad, h = {first[0]['time_step_s'] * 1e3:g} ms, same velocities v_n+1")
    b.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    io.save_png_atomic(fig, path, 110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", default=DEFAULT_CASES, help="NAME:METHOD,... (default: %(default)s)")
    parser.add_argument("--time_steps", default=DEFAULT_TIME_STEPS,
                        help="plant time steps, s (default: %(default)s)")
    parser.add_argument("--set", action="append", default=[], metavar="PATH=VALUE",
                        help="a scenario field for every case (a YAML overlay); repeatable")
    parser.add_argument("--replot", type=Path, metavar="JSON",
                        help="draw --figure from a study's JSON and run nothing")
    parser.add_argument("--out", type=Path, default=Path("docs/results/time_step_slip.json"))
    parser.add_argument("--figure", type=Path, default=Path("docs/figures/time_step_slip.png"))
    args = parser.parse_args(argv)
    if args.replot is not None:
        figure(json.loads(args.replot.read_text()), args.figure)
        return 0
    try:
        cases, steps = parse_cases(args.cases), parse_time_steps(args.time_steps)
        overlays = single_values(args.set, "time_step_slip.py")
    except ValueError as e:
        print(e, file=sys.stderr)
        return 2
    out = {"time_steps_s": steps, "overlays": overlays, "cases": {}}
    for name, method in cases:
        runs = []
        for h in steps:
            runs.append(r := run_case(name, method, h, overlays))
            print(f"{name} {method}, h = {h * 1e3:g} ms: {r['time_to_success_s']} s, "
                  f"slip {r['max_slip_mm']} mm; slip rate at q_n {r['solved_slip_rate_mm_s']} mm/s, at q_n+1 "
                  f"{r['updated_slip_rate_mm_s']} mm/s, predicted drift {r['bias_drift_rate_mm_s']} mm/s; "
                  f"{r['fastest_arm_joint']} at {r['fastest_arm_joint_speed_rad_s']} rad/s "
                  f"({r['wall_time_s']} s wall)", flush=True)
        slips = [r["max_slip_mm"] for r in runs]
        h0 = round(richardson(steps, slips), 4) if all(r["success"] for r in runs) else None
        out["cases"][f"{name} {method}"] = {"runs": runs, "slip_h0_mm": h0}
    out["git_commit"] = runs[0]["git_commit"]
    io.write_text_atomic(args.out, io.json_line(out) + "\n")
    figure(out, args.figure)
    print(io.json_line(out, compact=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
