"""The δ0 slip test (§IV-A, Fig. 6) on the FEM pad: ΔS/ΔN at the onset of slip from the continuum.

:mod:`tacman_drake.studies.slip` runs the paper's slip test on the station's pads (rigid 1.85,
distributed 1.22 on the μ 0.4 block; the paper measured ≈ 1.5 and chose δ0 = 1.5). This module
runs the same test on the Drake ``DeformableModel`` pad of :mod:`tacman_drake.studies.fem` — the
referee for the shape of the marker field — with the same readout, onset rule and fit.

The rig (:func:`run_fem_slip_trial`, set up by a :class:`FemSlipParams`), in the pad's sensor
frame S (= world; x = inward normal), gravity off:

- the FEM pad of :class:`~tacman_drake.studies.fem.FemRig`: the 24 × 24 × 4 mm gel meshed by
  :func:`~tacman_drake.studies.fem.make_gel_mesh`, its back face held by a fixed constraint to a
  rigid backing on a locked prismatic joint, markers the front-face material points at the 7 × 7
  marker positions (barycentric in their tetrahedra);
- a rigid plate — the block as the pad sees it: by default 15 mm along the pull and 24 mm across,
  slip.py's drawer bar, A = 15 × 24 mm, 35 markers under it — on the loader chain of
  :mod:`~tacman_drake.studies.fem` (prismatic x → y → z → revolute x, PD actuators, implicit in
  SAP). Axis x is a pure force axis: the normal force N ramps up over ``normal_ramp_time`` and
  is held through ``settle_time``. Axis y (the pull, S +y as fem.py's ``shear`` load) is a pure
  force axis too: from t_pull = ramp + settle the tangential force rises at ``pull_rate`` (N/s)
  until the plate slides. z and the twist are held by stiff PDs;
- friction is Drake's Coulomb friction (static = dynamic) between the gel (``gel.mu``) and the
  plate (``plate_mu``), combined as 2μ₁μ₂/(μ₁+μ₂) (:func:`~tacman_drake.studies.slip.combine_mu`).
  Nothing holds the plate on the gel but that friction: slip is whatever SAP does once the pull
  exceeds what the contact can carry.

Unlike slip.py's displacement-controlled pull (an arm at 5 mm/s), the pull here is a force ramp,
as the brief of issue 21 asks. While the plate is held it moves with the gel at about
``pull_rate``/k_t (30 N/s over the FEM's k_t ≈ 6–8 kN/m: 4–5 mm/s, slip.py's pull speed); once
the ramp passes the friction limit the plate accelerates away at (F − μN)/``pull_damping``.

Definitions, those of :mod:`tacman_drake.studies.slip` (one pad instead of two):

- markers are sampled at every plant step (no sensor system, so no sampling lag: a sample shows
  the state just stepped to); per marker ΔN = p_SM.x and ΔS = ‖p_SM.yz − C_0.yz‖ with C_0 the
  reading before contact (t = 0: the plate starts ``gap`` off the gel);
- **slip onset** (:func:`slip_onset_index`): the first sample of the pull at which the plate's
  speed relative to the gel surface under it (the mean velocity, along the pull, of the markers
  in the plate's footprint) exceeds half the pull speed — slip.py's default threshold, "from then
  on more of the pull goes into sliding than into shearing the gel". The pull speed is the
  plate's own speed here (slip.py's is the commanded 5 mm/s), so the threshold is
  ``onset_fraction`` (½) × the plate's speed, sample by sample, with a floor
  ``min_onset_speed`` (0.2 mm/s) for the first steps of the pull, when both speeds are ≈ 0; the
  rule is then the same at any ramp rate or gel modulus. ``onset_speed`` sets a fixed threshold
  (m/s) instead;
- the last held sample (:func:`held_index`) is the one before onset;
- **contact markers** (:func:`contact_markers`): ΔN ≥ ``contact_fraction`` × the deepest ΔN
  there (and ΔN > 0: the FEM face bulges out, ΔN < 0, beside the plate);
- per contact marker δ^M = the peak of its ΔS from the start of the pull to the last held sample
  (:func:`peak_shear`), ΔN its reading there; a trial's ΔS/ΔN at slip is mean δ^M / mean ΔN over
  its contact markers (slip.py's per-trial ``ratio``); the fit over trials is
  :func:`~tacman_drake.studies.slip.fit_delta0` over every contact marker of every trial
  (:func:`fit_trials`).

The FEM's contact does not let go at once as the rigid pad's does: its relative speed rises
smoothly through the onset threshold (partial slip spreading in from the contact's edges, on top
of SAP's regularised stiction, which the rigid pad shows too), and the friction force reaches
μ·F_n some 10–20 ms later, with ΔS still growing. ``FemSlipTrial.full_friction_index`` marks that
sample (F_t ≥ 0.95·μ·F_n, the solver's forces) and ``readout`` / ``fit_trials(at="full_friction")``
read ΔS/ΔN there too, as a bracket: slip.py's onset is the primary readout.

Pure functions (numpy only): :func:`slip_onset_index`, :func:`onset_threshold`, :func:`held_index`,
:func:`contact_markers`, :func:`peak_shear`, :func:`fit_trials`. pydrake is imported by
:func:`run_fem_slip_trial` and by :mod:`~tacman_drake.studies.fem` (the FEM parameters).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from tacman_drake.gripper import GelParams
from tacman_drake.studies.fem import FemParams
from tacman_drake.studies.slip import PAPER_DELTA0, PullTrial, combine_mu, fit_delta0, predicted_delta0
from tacman_drake.validation import (
    check_nonnegative,
    check_positive,
    check_positive_fields,
    check_real,
)

__all__ = ["PAPER_DELTA0", "FemSlipParams", "FemSlipTrial", "contact_markers", "fit_trials",
           "held_index", "onset_threshold", "peak_shear", "run_fem_slip_trial", "slip_onset_index"]


# ----------------------------------------------------------------------------------------------
# Pure analysis (slip.py's definitions)
# ----------------------------------------------------------------------------------------------

def slip_onset_index(t, rel_speed, t_pull: float, onset_speed) -> int:
    """Index of slip onset: the first sample with t ≥ t_pull at which |relative speed| exceeds
    ``onset_speed`` (m/s); −1 if none (slip.py's rule, ``run_slip_trial``).

    ``t``: (T,) sample times, s; ``rel_speed``: (T,) or (T, p) relative speeds along the pull, m/s
    (several surfaces, e.g. slip.py's two pads: the largest |speed| of any); ``onset_speed``: a
    threshold, m/s, or (T,) thresholds sample by sample (:func:`onset_threshold`).
    """
    t = np.asarray(t, dtype=float).ravel()
    v = np.abs(np.asarray(rel_speed, dtype=float).reshape(len(t), -1)).max(axis=1)
    thr = np.broadcast_to(np.asarray(onset_speed, dtype=float), t.shape)
    hits = np.nonzero((t >= t_pull - 1e-9) & (v > thr))[0]
    return int(hits[0]) if len(hits) else -1


def onset_threshold(pull_speed, fraction: float = 0.5, floor: float = 2e-4):
    """The onset rule's threshold, m/s: ``fraction`` × |pull speed| (slip.py's ½ × the pull
    speed), at least ``floor``. ``pull_speed``: m/s, a scalar or (T,) (sample by sample)."""
    return np.maximum(fraction * np.abs(np.asarray(pull_speed, dtype=float)), floor)


def held_index(onset_index: int, pull_index: int, n_samples: int, lag: int = 0) -> int:
    """The last sample that shows the plate held: onset − 1 + ``lag`` clipped to
    [pull_index, n_samples − 1] (slip.py's ``SlipTrial.peak_index``; ``lag`` 1 for a sensor
    slower than the plant step, 0 here); −1 if there was no onset."""
    if onset_index < 0:
        return -1
    return max(int(pull_index), min(int(onset_index) - 1 + int(lag), int(n_samples) - 1))


def contact_markers(dN, fraction: float) -> np.ndarray:
    """Contact mask: ΔN > 0 and ΔN ≥ ``fraction`` × the deepest ΔN (slip.py's rule), per pad.

    ``dN``: (n,) one pad's or (p, n) several pads' ΔN at the last held sample, m; returns a
    boolean array of the same shape."""
    dn = np.asarray(dN, dtype=float)
    return (dn > 0) & (dn >= fraction * dn.max(axis=-1, keepdims=True))


def peak_shear(dS, start: int, stop: int) -> np.ndarray:
    """δ^M per marker: the peak of ΔS over samples ``start`` … ``stop`` (inclusive) — the start of
    the pull to the last held sample. ``dS``: (T, …) → (…)."""
    dS = np.asarray(dS, dtype=float)
    if not 0 <= start <= stop < len(dS):
        raise ValueError(f"peak_shear: need 0 <= start <= stop < {len(dS)}, got {start}, {stop}")
    return dS[start : stop + 1].max(axis=0)


def fit_trials(trials: Sequence, at: str = "onset") -> dict:
    """slip.py's fit over trials: δ^M = δ0·ΔN through the origin over every contact marker of
    every trial that slipped (:func:`~tacman_drake.studies.slip.fit_delta0`), plus the same fit
    over the per-trial means (one point per normal force).

    ``trials``: :class:`FemSlipTrial` (or objects with ``slipped``, ``normal_force`` (N),
    ``dN_onset``, ``dM`` (1-D, m) and, for ``at="full_friction"``, ``full_friction_index`` and
    ``readout``). ``at``: "onset" (slip.py's readout, the last held sample) or "full_friction"
    (the readout where the contact first carries full friction; trials that never do are left
    out). Returns {"delta0", "r2", "delta0_means", "r2_means", "n_points", "n_trials",
    "normal_forces", "ratios"} (per-trial mean δ^M / mean ΔN); raises ValueError for an unknown
    ``at`` or if no trial qualifies."""
    if at not in ("onset", "full_friction"):
        raise ValueError(f"fit_trials: at must be 'onset' or 'full_friction', got {at!r}")
    points = []
    for tr in trials:
        if not tr.slipped:
            continue
        if at == "onset":
            points.append((tr.normal_force, tr.dN_onset, tr.dM))
        elif tr.full_friction_index >= 0:
            points.append((tr.normal_force, *tr.readout(tr.full_friction_index)))
    if not points:
        raise ValueError("fit_trials: no trial slipped"
                         + ("" if at == "onset" else " and reached full friction"))
    dN = np.concatenate([np.asarray(p[1], dtype=float).ravel() for p in points])
    dM = np.concatenate([np.asarray(p[2], dtype=float).ravel() for p in points])
    delta0, r2 = fit_delta0(dN, dM)
    means_dN = [float(np.mean(p[1])) for p in points]
    means_dM = [float(np.mean(p[2])) for p in points]
    delta0_means, r2_means = fit_delta0(means_dN, means_dM)
    return {"delta0": delta0, "r2": r2, "delta0_means": delta0_means, "r2_means": r2_means,
            "n_points": int(dN.size), "n_trials": len(points),
            "normal_forces": [float(p[0]) for p in points],
            "ratios": [m / n for n, m in zip(means_dN, means_dM)]}


# ----------------------------------------------------------------------------------------------
# Parameters
# ----------------------------------------------------------------------------------------------

@dataclass
class FemSlipParams:
    """One press-and-pull trial on the FEM pad (:func:`run_fem_slip_trial`; the rig is the module
    docstring's). Everything but ``normal_force`` has a default. :meth:`validate` raises
    ValueError naming the field (``FemSlipParams.plate_mu must be …``);
    :func:`run_fem_slip_trial` calls it.
    """

    normal_force: float
    """Normal force pressing the plate into the gel, N (slip.py's grasp force per pad)."""
    plate_mu: float = 0.4
    """Coulomb coefficient of the plate (static = dynamic), dimensionless; Drake combines it with
    ``gel.mu``: 0.4 on the gel's 0.8 gives 0.53 (slip.py's block), 0.8 gives 0.8 (the handle)."""
    gel: GelParams = field(default_factory=GelParams)
    """The gel: size, marker grid, μ, and (through ``fem``) the FEM modulus."""
    fem: FemParams = field(default_factory=FemParams)
    """The FEM pad: mesh resolution, material, time step (fem.py's, 12 × 12 × 3 cells, 2 ms)."""
    plate_size: tuple[float, float] = (0.015, 0.024)
    """(along the pull = S y, across it = S z), m. Default: slip.py's block, 15 mm deep along the
    pull and as wide as the 24 mm pad (A = 15 × 24 mm)."""
    plate_thickness: float = 0.010
    """Plate thickness along S x, m."""
    plate_mass: float = 0.02
    """Plate mass, kg (fem.py's ``LoadParams.plate_mass``)."""
    gap: float = 0.1e-3
    """Initial gap plate ↔ gel face, m."""
    normal_ramp_time: float = 0.1
    """The normal force ramps from 0 to ``normal_force`` over this time, s."""
    settle_time: float = 0.05
    """Hold after the normal ramp before the pull starts, s (the FEM's creep time constant is
    its Rayleigh β, 5 ms)."""
    pull_rate: float = 30.0
    """Rate of the tangential force ramp, N/s (the held plate moves at ≈ pull_rate/k_t, 4–5 mm/s)."""
    pull_damping: float = 20.0
    """Viscous damping of the pull axis, N·s/m (≈ critical for the plate on the gel's k_t; it
    takes pull_damping·pull_rate/k_t ≈ 0.1 N of the pull while the plate is held)."""
    normal_damping: float = 50.0
    """Viscous damping of the normal axis, N·s/m (fem.py's force axes)."""
    onset_fraction: float = 0.5
    """Slip onset when the relative speed exceeds this × the plate's speed (slip.py's ½ × the
    pull speed), dimensionless, in (0, 1]."""
    min_onset_speed: float = 2.0e-4
    """…and at least this, m/s (the first steps of the pull, both speeds ≈ 0)."""
    onset_speed: float | None = None
    """A fixed relative-speed threshold of slip onset instead, m/s (None: the rule above). 2.5
    mm/s is slip.py's default at its 5 mm/s pull; here it fires earlier the faster the ramp or
    the softer the gel (the held plate's own speed, ≈ pull_rate/k_t, is 4–5 mm/s at the
    defaults)."""
    time_step: float | None = None
    """Plant step, s (None: ``fem.time_step``)."""
    simulation_time: float = 1.0
    """Cap on the simulated time, s (> normal_ramp_time + settle_time)."""
    post_onset_time: float = 0.02
    """Keep simulating at least this long after onset (to show the slide), s."""
    max_post_onset_time: float = 0.15
    """…and on until the contact carries full friction (``full_friction_fraction``; the FEM's
    contact slips gradually, see ``FemSlipTrial.full_friction_index``), but no longer than this
    after onset, s (≥ ``post_onset_time``), nor past a slide of ``max_slide``."""
    max_slide: float = 0.002
    """Stop once the plate has slid this far on the gel, m (a 15 mm plate on the 24 mm pad leaves
    the pad's face after 4.5 mm)."""
    full_friction_fraction: float = 0.95
    """The contact carries full friction when F_t ≥ this × μ·F_n (the contact solver's forces), in
    (0, 1]: a diagnostic beside the onset (``FemSlipTrial.full_friction_index``). Not 1: SAP's
    regularised friction approaches μ·F_n only as the sliding speed grows (at 16 N, 0.97 μ·F_n
    50 ms after onset)."""
    contact_fraction: float = 0.5
    """Contact markers have ΔN ≥ this × the deepest ΔN at the last held sample, in [0, 1]."""

    @property
    def t_pull(self) -> float:
        """Start of the tangential ramp, s."""
        return float(self.normal_ramp_time + self.settle_time)

    def resolved_time_step(self) -> float:
        return float(self.fem.time_step if self.time_step is None else self.time_step)

    def validate(self) -> None:
        """Raises ValueError naming the offending ``FemSlipParams.`` field (``fem.…`` and
        ``gel.…`` for the nested ones)."""
        P = "FemSlipParams."
        if not isinstance(self.gel, GelParams):
            raise ValueError(f"{P}gel must be a GelParams, got {type(self.gel).__name__}")
        if not isinstance(self.fem, FemParams):
            raise ValueError(f"{P}fem must be a FemParams, got {type(self.fem).__name__}")
        check_positive_fields(self, P, ("normal_force", "plate_thickness", "plate_mass",
                                        "normal_ramp_time", "pull_rate", "pull_damping",
                                        "normal_damping", "min_onset_speed", "simulation_time"))
        if not 0 < check_real(P + "onset_fraction", self.onset_fraction) <= 1:
            raise ValueError(f"{P}onset_fraction must be in (0, 1], got {self.onset_fraction}")
        if self.onset_speed is not None:
            check_positive(P + "onset_speed", self.onset_speed)
        for name in ("plate_mu", "gap", "settle_time", "post_onset_time"):
            check_nonnegative(P + name, getattr(self, name))
        check_positive(P + "max_slide", self.max_slide)
        if not check_nonnegative(P + "max_post_onset_time", self.max_post_onset_time) >= self.post_onset_time:
            raise ValueError(f"{P}max_post_onset_time must be >= post_onset_time = {self.post_onset_time} s, "
                             f"got {self.max_post_onset_time}")
        if not 0 < check_real(P + "full_friction_fraction", self.full_friction_fraction) <= 1:
            raise ValueError(f"{P}full_friction_fraction must be in (0, 1], "
                             f"got {self.full_friction_fraction}")
        if not 0 <= check_real(P + "contact_fraction", self.contact_fraction) <= 1:
            raise ValueError(f"{P}contact_fraction must be in [0, 1], got {self.contact_fraction}")
        try:
            size = tuple(self.plate_size)
        except TypeError:
            size = (self.plate_size,)
        if len(size) != 2:
            raise ValueError(f"{P}plate_size must be two lengths > 0 (along, across the pull; m), "
                             f"got {size}")
        for k, x in enumerate(size):
            check_positive(f"{P}plate_size[{k}]", x)
        if self.time_step is not None:
            check_positive(P + "time_step", self.time_step)
        if not self.simulation_time > self.t_pull:
            raise ValueError(f"{P}simulation_time must exceed normal_ramp_time + settle_time = "
                             f"{self.t_pull} s (the start of the pull), got {self.simulation_time}")
        self.fem.validate(P + "fem.")
        G = P + "gel."
        check_positive_fields(self.gel, G, ("width", "length", "thickness", "hydroelastic_modulus"))
        check_nonnegative(G + "mu", self.gel.mu)
        rest = self.gel.marker_positions()
        if not np.any((np.abs(rest[:, 1]) < size[0] / 2) & (np.abs(rest[:, 2]) < size[1] / 2)):
            raise ValueError(f"{P}plate_size {size} m covers no marker (the markers' footprint "
                             f"speed is the gel surface's)")


# ----------------------------------------------------------------------------------------------
# The trial
# ----------------------------------------------------------------------------------------------

@dataclass
class FemSlipTrial(PullTrial):
    """One press-and-pull trial on the FEM pad (:func:`run_fem_slip_trial`).

    Arrays over samples have length T (one per plant step, ``t`` ascending); per-marker arrays
    are (T, n), n = rows·cols markers. Lengths in m, forces in N, speeds in m/s, times in s; the
    pull starts at ``t_pull``. ``to_arrays`` / ``from_arrays`` round-trip it through ``np.savez``.
    """

    normal_force: float
    """Commanded normal force, N."""
    plate_mu: float
    gel_mu: float
    mu_combined: float
    """Drake's combined coefficient (:func:`~tacman_drake.studies.slip.combine_mu`)."""
    plate_size: np.ndarray
    """(along the pull, across), m."""
    contact_area: float
    """Nominal flat contact area, plate footprint ∩ pad, m²."""
    delta0_hydro_predicted: float
    """What the station's rigid pad predicts for this contact, μ·E·A/(H·k_s) (slip.py's
    ``predicted_delta0``; the FEM has no such closed form)."""
    pull_rate: float
    t_pull: float
    time_step: float
    resolution: np.ndarray
    """FEM cells (n_y, n_z, n_x)."""
    youngs_modulus: float
    """The FEM's E, Pa."""
    t: np.ndarray
    """(T,) sample times."""
    dN: np.ndarray
    """(T, n) normal deformation p_SM.x per marker."""
    dS: np.ndarray
    """(T, n) shear ‖p_SM.yz − C_0.yz‖ per marker."""
    slip: np.ndarray
    """(T,) ground truth: plate position minus the mean position of the footprint markers, along
    the pull, from its value at the start of the pull (≈ 0 while held)."""
    rel_speed: np.ndarray
    """(T,) plate speed minus the mean speed of the footprint markers, along the pull."""
    plate_speed: np.ndarray
    """(T,) the plate's speed along the pull (the pull speed of the onset rule)."""
    onset_threshold: np.ndarray
    """(T,) the onset rule's threshold on |``rel_speed``| (:func:`onset_threshold`)."""
    plate_q: np.ndarray
    """(T, 4) loader state: plate x (depth into the gel), y (pull), z, θx."""
    applied_force: np.ndarray
    """(T,) the commanded tangential force (the ramp), N."""
    contact_normal: np.ndarray
    """(T,) the contact solver's force on the gel along S +x (into the gel), N."""
    contact_friction: np.ndarray
    """(T,) the contact solver's force on the gel along the pull (S +y), N."""
    markers_rest: np.ndarray
    """(n, 3) undeformed p_SM."""
    footprint: np.ndarray
    """(n,) markers under the plate's footprint (their mean motion is the gel surface's)."""
    onset_index: int = -1
    """Index in ``t`` of slip onset (−1: no slip before the time cap)."""
    contact: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    """(n,) contact markers at the last held sample."""
    contact_fraction: float = 0.5
    """The contact-marker rule's fraction (:func:`contact_markers`)."""
    full_friction_fraction: float = 0.95
    """F_t ≥ this × μ·F_n counts as full friction (``full_friction_index``)."""
    wall_time: float = 0.0


    @property
    def peak_index(self) -> int:
        """The last held sample (:func:`held_index`, no sensor lag); −1 if no slip."""
        return held_index(self.onset_index, self.pull_index, len(self.t))

    def _need_slip(self):
        if not self.slipped:
            raise ValueError(f"the trial at {self.normal_force} N did not slip before "
                             f"t = {self.t[-1]:.3f} s")

    @property
    def dN_onset(self) -> np.ndarray:
        """ΔN of the contact markers at the last held sample, m."""
        self._need_slip()
        return self.dN[self.peak_index][self.contact]

    @property
    def dM(self) -> np.ndarray:
        """δ^M of the contact markers (same order as ``dN_onset``), m."""
        self._need_slip()
        return peak_shear(self.dS, self.pull_index, self.peak_index)[self.contact]

    def readout(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(ΔN, δ^M) of the contact markers as if sample ``k`` were the last held one: contact
        markers by :func:`contact_markers` on ΔN at ``k``, δ^M the peak ΔS from the start of the
        pull to ``k``, m. ``readout(peak_index)`` is (``dN_onset``, ``dM``)."""
        k0 = self.pull_index
        if not k0 <= k < len(self.t):
            raise ValueError(f"readout: sample {k} is not in the pull ({k0} … {len(self.t) - 1})")
        c = contact_markers(self.dN[k], self.contact_fraction)
        return self.dN[k][c], peak_shear(self.dS, k0, k)[c]

    @property
    def full_friction_index(self) -> int:
        """First pull sample at which the contact carries full friction, F_t ≥
        ``full_friction_fraction``·μ·F_n (the solver's forces); −1 if never.

        A diagnostic beside the onset: the FEM's contact slips gradually (partial slip spreading
        in from the contact's edge on top of SAP's stiction creep), so the onset rule's relative
        speed is passed before the whole contact slides, and ΔS still grows up to here."""
        k0 = self.pull_index
        fn, ft = self.contact_normal[k0:], self.contact_friction[k0:]
        hits = np.nonzero((fn > 0) & (ft >= self.full_friction_fraction * self.mu_combined * fn))[0]
        return k0 + int(hits[0]) if len(hits) else -1

    @property
    def ratio(self) -> float:
        """ΔS/ΔN at slip: mean δ^M / mean ΔN over the contact markers (slip.py's per-trial
        ratio)."""
        return float(self.dM.mean() / self.dN_onset.mean())

    def stuck_end(self, fraction: float = 0.85) -> int:
        """First pull sample at which the mean ΔS of the contact markers reaches ``fraction`` of
        its peak (slip.py's 85 %): before it the contact is clearly held."""
        self._need_slip()
        k0, k1 = self.pull_index, self.peak_index
        ds = self.dS[:, self.contact].mean(axis=1)
        above = np.nonzero(ds[k0:] >= fraction * ds[k0 : k1 + 1].max())[0]
        return k0 + int(above[0]) if len(above) else k1

    @property
    def max_stuck_speed(self) -> float:
        """Largest |relative speed| while the shear is below 85 % of its peak (stiction creep), m/s."""
        k0, k1 = self.pull_index, self.stuck_end()
        return float(np.abs(self.rel_speed[k0:k1]).max()) if k1 > k0 else 0.0

    @property
    def max_stuck_slip(self) -> float:
        """Largest |slip| while the shear is below 85 % of its peak, m."""
        k0, k1 = self.pull_index, self.stuck_end()
        return float(np.abs(self.slip[k0:k1]).max()) if k1 > k0 else 0.0

    def summary(self) -> dict:
        """The trial's scalars (SI units)."""
        base = {"normal_force": self.normal_force, "plate_mu": self.plate_mu,
                "mu_combined": self.mu_combined, "slipped": self.slipped,
                "resolution": [int(r) for r in self.resolution], "time_step": self.time_step,
                "youngs_modulus": self.youngs_modulus, "wall_time": self.wall_time,
                "simulated_time": float(self.t[-1]) if len(self.t) else 0.0}
        if not self.slipped:
            return base
        i = self.peak_index
        dn, dm = self.dN_onset, self.dM
        fn, ft = float(self.contact_normal[i]), float(self.contact_friction[i])
        base.update({
            "onset_time": self.onset_time,
            "n_markers": int(dn.size),
            "dN_mean": float(dn.mean()), "dM_mean": float(dm.mean()),
            "dN_max": float(dn.max()), "dM_max": float(dm.max()),
            "ratio": self.ratio,
            "ratio_of_max": float(dm.max() / dn.max()),
            "delta0_hydro_predicted": self.delta0_hydro_predicted,
            "contact_normal_force": fn, "contact_friction_force": ft,
            "friction_over_normal": ft / fn if fn > 0 else math.nan,
            "applied_force_at_onset": float(self.applied_force[i]),
            "max_stuck_speed": self.max_stuck_speed,
            "max_stuck_slip": self.max_stuck_slip,
            "slip_after": float(self.slip[-1]),
            "rel_speed_after": float(self.rel_speed[-1]),
            "slip_at_onset": float(self.slip[self.onset_index]),
            "plate_speed_at_onset": float(self.plate_speed[self.onset_index]),
            "rel_speed_at_onset": float(self.rel_speed[self.onset_index]),
        })
        kf = self.full_friction_index
        if kf >= 0:
            dn_f, dm_f = self.readout(kf)
            base.update({"full_friction_time": float(self.t[kf] - self.t_pull),
                         "n_markers_full": int(dn_f.size), "dN_mean_full": float(dn_f.mean()),
                         "dM_mean_full": float(dm_f.mean()),
                         "ratio_full_friction": float(dm_f.mean() / dn_f.mean()),
                         "slip_at_full_friction": float(self.slip[kf]),
                         "rel_speed_at_full_friction": float(self.rel_speed[kf])})
        return base



# Stiff holds of the loader's z and twist axes (fem.py's).
_K_HOLD_LIN = 1.0e6   # N/m
_K_HOLD_ROT = 50.0    # N·m/rad


def run_fem_slip_trial(params: FemSlipParams, log=None) -> FemSlipTrial:
    """Presses a rigid plate onto the FEM pad with ``params.normal_force``, ramps a tangential
    force at ``params.pull_rate`` until the plate slides and records the markers every step; see
    the module docstring for the rig and :class:`FemSlipParams` for the set-up. ``log(str)``, if
    given, gets a progress line about every 0.05 s of simulated time.

    Raises TypeError for a non-FemSlipParams, ValueError for a bad ``params``
    (:meth:`FemSlipParams.validate`, before anything is built) and RuntimeError (from Drake) if
    the SAP solver fails to converge.
    """
    if not isinstance(params, FemSlipParams):
        raise TypeError(f"run_fem_slip_trial takes a FemSlipParams, e.g. "
                        f"FemSlipParams(normal_force=8.0), got {type(params).__name__}")
    params.validate()

    from pydrake.geometry import AddContactMaterial, Box, GeometryInstance, ProximityProperties
    from pydrake.math import RigidTransform
    from pydrake.multibody.fem import DeformableBodyConfig
    from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction
    from pydrake.multibody.tree import (
        FixedOffsetFrame,
        PdControllerGains,
        PrismaticJoint,
        RevoluteJoint,
        SpatialInertia,
    )
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from tacman_drake.proximity import rigid_hydroelastic_properties
    from tacman_drake.studies.fem import make_gel_mesh, material_model, plant_config

    wall0 = time.perf_counter()
    gel, fem = params.gel, params.fem
    dt = params.resolved_time_step()
    N, rate = float(params.normal_force), float(params.pull_rate)
    t_ramp, t_pull = float(params.normal_ramp_time), params.t_pull
    along, across = (float(x) for x in params.plate_size)
    mu_c = combine_mu(gel.mu, params.plate_mu)
    area = min(along, gel.width) * min(across, gel.length)
    E = fem.modulus(gel)

    # --- the FEM pad (as fem.FemRig) ---
    mesh = make_gel_mesh(gel, fem.resolution)
    rest = gel.marker_positions()
    n = len(rest)
    marker_tets, marker_w = mesh.barycentric(rest)
    marker_vertices = mesh.tets[marker_tets]  # (n, 4)
    footprint = (np.abs(rest[:, 1]) < along / 2) & (np.abs(rest[:, 2]) < across / 2)  # validate: ≥ 1
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(plant_config(dt), builder)
    props = ProximityProperties()
    AddContactMaterial(dissipation=gel.hunt_crossley_dissipation,
                       friction=CoulombFriction(gel.mu, gel.mu), properties=props)
    instance = GeometryInstance(RigidTransform(), mesh.drake_shape(), "gel_fem")
    instance.set_proximity_properties(props)
    config = DeformableBodyConfig()
    config.set_youngs_modulus(E)
    config.set_poissons_ratio(fem.poissons_ratio)
    config.set_mass_density(fem.mass_density)
    config.set_stiffness_damping_coefficient(fem.stiffness_damping)
    config.set_material_model(material_model(fem.material))
    model = plant.mutable_deformable_model()
    body_id = model.RegisterDeformableBody(instance, config, 1.0)
    H, tb = gel.thickness, 0.006
    backing = plant.AddRigidBody("backing", SpatialInertia.SolidBoxWithMass(0.06, tb, gel.width, gel.length))
    frame = plant.AddFrame(FixedOffsetFrame("backing_rail", plant.world_frame(),
                                            RigidTransform([H + tb / 2, 0.0, 0.0])))
    backing_joint = plant.AddJoint(PrismaticJoint("backing_x", frame, backing.body_frame(), [1.0, 0.0, 0.0]))
    slab = Box(0.2e-3, gel.width + 2e-3, gel.length + 2e-3)
    model.AddFixedConstraint(body_id, backing, RigidTransform([-(H + tb / 2), 0.0, 0.0]), slab,
                             RigidTransform([-tb / 2, 0.0, 0.0]))

    # --- the plate on its x → y → z → θx chain (fem._Loader's, with force axes x and y) ---
    loader = plant.AddModelInstance("loader")
    tiny = SpatialInertia.SolidBoxWithMass(0.001, 0.01, 0.01, 0.01)
    links = [plant.AddRigidBody(f"loader_{a}", loader, tiny) for a in ("x", "y", "z")]
    t_plate = float(params.plate_thickness)
    plate_box = Box(t_plate, along, across)
    plate = plant.AddRigidBody("plate", loader, SpatialInertia.SolidBoxWithMass(
        params.plate_mass, t_plate, along, across))
    X_PG = RigidTransform([-t_plate / 2, 0.0, 0.0])  # plate frame at the centre of its face
    plate_geometry = plant.RegisterCollisionGeometry(
        plate, X_PG, plate_box, "plate",
        rigid_hydroelastic_properties(params.plate_mu, resolution_hint=fem.contact_resolution_hint))
    m_chain = params.plate_mass + 0.003
    inertia = params.plate_mass * (along**2 + across**2) / 12.0
    gains = [(0.0, params.normal_damping), (0.0, params.pull_damping),
             (_K_HOLD_LIN, 2.0 * math.sqrt(_K_HOLD_LIN * m_chain)),
             (_K_HOLD_ROT, max(2.0 * math.sqrt(_K_HOLD_ROT * inertia), 1e-3))]
    parents = [plant.world_frame()] + [b.body_frame() for b in links]
    children = [b.body_frame() for b in links] + [plate.body_frame()]
    joints = []
    for k, (name, P, C) in enumerate(zip(("x", "y", "z", "theta"), parents, children)):
        joint = plant.AddJoint(PrismaticJoint(f"loader_{name}", P, C, np.eye(3)[k]) if k < 3
                               else RevoluteJoint(f"loader_{name}", P, C, [1.0, 0.0, 0.0]))
        plant.AddJointActuator(f"loader_{name}", joint, 1e4).set_controller_gains(
            PdControllerGains(p=gains[k][0], d=gains[k][1]))
        joints.append(joint)
    joints[0].set_default_translation(-params.gap)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()

    # Feed-forward: normal ramp 0 → N over [0, t_ramp], then held; pull (t − t_pull)⁺·rate.
    t_end = float(params.simulation_time) + 1.0
    breaks = [0.0, t_ramp, t_pull, t_end]
    u = np.array([[0.0, N, N, N], [0.0, 0.0, 0.0, rate * (t_end - t_pull)],
                  [0.0] * 4, [0.0] * 4])
    src_u = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(breaks, u)))
    src_x = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
        [0.0, t_end], np.zeros((8, 2)))))  # desired state: every axis at 0 (x, y unused: p = 0)
    builder.Connect(src_u.get_output_port(), plant.get_actuation_input_port(loader))
    builder.Connect(src_x.get_output_port(), plant.get_desired_state_input_port(loader))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.set_target_realtime_rate(0.0)
    context = simulator.get_mutable_context()
    pc = plant.GetMyMutableContextFromRoot(context)
    backing_joint.Lock(pc)
    dm = plant.deformable_model()

    def marker_state():
        q = dm.GetPositions(pc, body_id).T  # (V, 3)
        v = dm.GetVelocities(pc, body_id).T
        p = np.einsum("kj,kjd->kd", marker_w, q[marker_vertices])
        pv = np.einsum("kj,kjd->kd", marker_w, v[marker_vertices])
        return p, pv

    simulator.Initialize()
    C0 = marker_state()[0].copy()  # the reading before contact
    log_ = {key: [] for key in ("t", "dN", "dS", "surf_y", "rel", "vp", "thr", "q", "Fn", "Ft", "Fa")}
    onset, k, full = -1, 0, False
    next_log = 0.05
    mu_full = params.full_friction_fraction * mu_c
    rel0 = None  # plate minus surface position at the start of the pull
    while (k + 1) * dt <= params.simulation_time + 1e-12:
        k += 1
        t = k * dt
        simulator.AdvanceTo(t)
        p, pv = marker_state()
        q = np.array([joints[i].get_translation(pc) for i in range(3)] + [joints[3].get_angle(pc)])
        v_plate = joints[1].get_translation_rate(pc)
        surf_y = float(p[footprint, 1].mean())
        rel = float(v_plate - pv[footprint, 1].mean())
        thr = float(params.onset_speed if params.onset_speed is not None else onset_threshold(
            v_plate, params.onset_fraction, params.min_onset_speed))
        Fn = Ft = 0.0
        results = plant.get_contact_results_output_port().Eval(pc)
        for i in range(results.num_deformable_contacts()):
            info = results.deformable_contact_info(i)
            if info.id_B() == plate_geometry:  # A is the gel: F_Ac_W is the plate's force on it
                F = info.F_Ac_W().translational()
                Fn += float(F[0])
                Ft += float(F[1])
        log_["t"].append(t)
        log_["dN"].append(p[:, 0].copy())
        log_["dS"].append(np.linalg.norm(p[:, 1:] - C0[:, 1:], axis=1))
        log_["surf_y"].append(surf_y)
        log_["rel"].append(rel)
        log_["vp"].append(v_plate)
        log_["thr"].append(thr)
        log_["q"].append(q)
        log_["Fn"].append(Fn)
        log_["Ft"].append(Ft)
        log_["Fa"].append(rate * max(t - t_pull, 0.0))
        if t >= t_pull - 1e-9:
            if rel0 is None:
                rel0 = q[1] - surf_y
            full = full or (Fn > 0 and Ft >= mu_full * Fn)
            if onset < 0 and abs(rel) > thr:
                onset, t_onset = len(log_["t"]) - 1, t
        if log is not None and t >= next_log - 1e-12:
            next_log += 0.05
            log(f"  t = {t:.3f} s: F_n {Fn:6.3f} N, F_t {Ft:6.3f} N (applied {log_['Fa'][-1]:6.3f}), "
                f"rel speed {rel * 1e3:7.3f} mm/s, max ΔS {log_['dS'][-1].max() * 1e3:.3f} mm, "
                f"max ΔN {p[:, 0].max() * 1e3:.3f} mm, wall {time.perf_counter() - wall0:.0f} s")
        if onset >= 0 and t >= t_onset + params.post_onset_time - 1e-12 and (
                full or t >= t_onset + params.max_post_onset_time - 1e-12
                or abs(q[1] - surf_y - rel0) >= params.max_slide):
            break

    arr = {key: np.asarray(value, dtype=float) for key, value in log_.items()}
    t_arr = arr["t"]
    k_pull = int(np.searchsorted(t_arr, t_pull - 1e-9))
    plate_y = arr["q"][:, 1]
    rel_pos = plate_y - arr["surf_y"]
    slip = rel_pos - rel_pos[min(k_pull, len(rel_pos) - 1)]
    if slip_onset_index(t_arr, arr["rel"], t_pull, arr["thr"]) != onset:  # the same rule twice
        raise RuntimeError("run_fem_slip_trial: the online onset disagrees with slip_onset_index")
    contact = np.zeros(n, bool)
    if onset >= 0:
        contact = contact_markers(arr["dN"][held_index(onset, k_pull, len(t_arr))],
                                  params.contact_fraction)
    return FemSlipTrial(
        normal_force=N, plate_mu=float(params.plate_mu), gel_mu=float(gel.mu), mu_combined=mu_c,
        plate_size=np.array([along, across]), contact_area=area,
        delta0_hydro_predicted=predicted_delta0(dataclasses.replace(gel, shear_model="rigid"), mu_c, area),
        pull_rate=rate, t_pull=t_pull, time_step=dt,
        resolution=np.array(fem.resolution, dtype=int), youngs_modulus=E, t=t_arr, dN=arr["dN"],
        dS=arr["dS"], slip=slip, rel_speed=arr["rel"], plate_speed=arr["vp"],
        onset_threshold=arr["thr"], plate_q=arr["q"], applied_force=arr["Fa"],
        contact_normal=arr["Fn"], contact_friction=arr["Ft"], markers_rest=rest, footprint=footprint,
        onset_index=int(onset), contact=contact, contact_fraction=float(params.contact_fraction),
        full_friction_fraction=float(params.full_friction_fraction), wall_time=time.perf_counter() - wall0)
