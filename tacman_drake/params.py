"""The methods' parameters: the scenario's ``controller`` and ``servo`` blocks.

Plain dataclasses (numpy only), loaded by ``yaml_load_typed`` as part of
:class:`tacman_drake.scenario.Scenario`, so that the schema layer needs none of the systems;
:class:`tacman_drake.controller.TacManController` and :class:`tacman_drake.servo.TacManServo` read
them. Every field has its unit where it is defined.
"""

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from tacman_drake import contact
from tacman_drake.validation import check_positive_fields


@dataclass
class TacManParams:
    """Table I of the paper, plus the controller's timing. Lengths in m, times in s."""

    e_n: float = 2.0e-3
    """Normal elastic limit, m."""
    e_s: float = 3.0e-3
    """Shear elastic limit (e_n·δ0), m."""
    delta0: float = 1.5
    """No-slip bound on ΔS/ΔN, dimensionless."""
    d: float = 0.4e-3
    """Bound on the mean deviation from C_1, m."""
    alpha: float = 0.6
    """Safety margin: a constraint 'reaches its bound' at α × bound."""
    direction_G: list[float] = field(default_factory=lambda: [0.0, 0.0, -1.0])
    """Preliminary direction r in the gripper frame G (default: straight back from the handle)."""
    period: float = 0.02
    """Control period, s. One execution increment per tick."""
    direction_adaptation: float = 0.5
    """Beyond the paper (0 = the paper's fixed r; default 0.5): after each cycle, blend r towards the
    direction the gripper actually travelled over that cycle (proprioception, expressed in G) with
    this gain in [0, 1]. The travelled chord includes the recovery's correction, so r converges to
    the handle's local path tangent."""
    tilt_from_normal: bool = True
    """Beyond the paper (False = the paper's plain Kabsch): in a recovery, take the rotation about
    G's in-plane axes (y, along the bar; z, the approach) from the change of each pad's ΔN plane
    (``contact.normal_slopes``), keep Kabsch's twist about the closing axis x and re-fit the
    translation. Kabsch mixes the normal field with the tangential marker motion; when the handle
    rolls about its own bar without shearing the gel (edge-loaded, the contact slides), the
    missing shear outvotes the ΔN gradient and Kabsch sees ≈ 3 % of the roll (the bottom-hinged
    door, vertical bars on side doors, the ice machine's lid)."""
    increment_scale: Optional[float] = None
    """Execution increment = increment_scale·ε per tick; None: δ0, the paper's ε·δ0."""
    max_speed: float = 0.02
    """Cap on the execution speed, m/s: the increment per tick is min(ε·δ0, max_speed·period).
    The method is quasi-static; a faster pull makes the gel's dynamic lag (handle inertia on the
    shear stiffness) read as deviation."""
    speed_ramp_time: float = 0.25
    """Execution starts from rest: the speed ramps linearly to max_speed over this time, s."""
    recovery_speed: float = 0.01
    """Translational speed limit of the recovery motion, m/s (the command glides to T_r·T⁻¹)."""
    recovery_angular_speed: float = 0.15
    """Rotational speed limit of the recovery motion, rad/s."""
    recover_settle_time: float = 0.06
    """Wait after each recovery command before the contact is measured again, s."""
    resume_fraction: float = 0.5
    """Leave recovery when f_d < resume_fraction·α·d and no other constraint is at its bound."""
    max_recovery_iterations: int = 6
    """Kabsch iterations per recovery before execution resumes anyway."""
    min_correspondences: int = 4
    """Per pad: fewer markers in contact in both C_i and C_1 means the contact is lost."""
    travel_budget: float = 3.0
    """Total commanded execution travel before stopping, m: a safety cap set by the operator, not
    a model of the object. Execution travel is mostly undone by the recoveries that follow it (a
    door opened 60° commands ≈ 0.5 m; a 0.66 m playboard groove ≈ 0.65 m), so the cap sits well
    above the longest task (0.6 m stopped `cabinet_right` at 50° and `pb2_0` at 90 %)."""
    stall_cycles: int = 8
    """Stop when the measured gripper moved less than stall_distance over this many cycles."""
    stall_distance: float = 3.0e-3
    """How far the measured gripper must move over ``stall_cycles`` cycles not to count as stalled, m."""
    max_cycles: int = 1000
    """Execute–recover cycles before the episode stops (termination ``max_cycles``), a safety cap."""
    epsilon_floor: float = contact.SIM_EPSILON
    """Lowest contact threshold, m (the paper's simulated ε)."""
    epsilon_fraction: float = 0.5
    """ε = max(floor, fraction·ΔN₍₈₎), see contact.adaptive_epsilon."""
    direction_min_chord: float = 0.5e-3
    """m: a cycle whose travelled chord is shorter than this leaves r as it was (the direction of
    a shorter chord is mostly the recovery's noise)."""
    stale_periods: float = 15.0
    """Frame periods (as measured from the stamps) with no new sequence number on a pad after
    which the pad counts as stale (it stopped publishing): the command is held and the episode
    ends ``sensor_stale``. A missing, repeated or late frame is no new frame, never a fault. 15:
    under ``gelsight_mini`` (a third of the frames dropped or repeated) a gap of 15 periods comes
    once in ≈ 4.5·10⁶ frames, 3·10⁻⁴ per 60 s episode; on the ideal sensor it is 0.15 s."""
    stale_timeout: float = 0.1
    """s: the least time without a new frame that counts as stale, whatever the frame rate."""
    grasp_dN_limit: float = 0.9
    """Fraction of α·e_n: a grasp whose settling ΔN_max (either pad, any marker) passes
    grasp_dN_limit·α·e_n (1.08 mm by default; the default squeeze gives ≤ 1.03 mm on every object)
    has its squeeze reduced before the pull — for both methods, as part of the grasp stage — rather
    than starting a pull already at its bound (an off-centre grasp edge-loads the gel: 10 mm
    offsets gave 1.1–1.7 mm)."""
    grasp_dN_target: float = 0.75
    """Fraction of α·e_n the reduced squeeze aims ΔN_max at (0.9 mm): the force is scaled by
    target/ΔN_max (ΔN grows about linearly with the squeeze, ΔN = F·H/(E·A))."""
    grasp_min_force_fraction: float = 0.4
    """The squeeze is never reduced below this fraction of ``grasp.force`` (friction must still
    carry the pull)."""
    grasp_regulation_wait: float = 0.1
    """s: after a reduction, the gel settles this long before ΔN is read again; the calibration
    waits ``grasp.settle_time`` after the last reduction."""

    def validate(self) -> None:
        if self.increment_scale is not None and not self.increment_scale > 0:
            raise ValueError("controller.increment_scale must be positive or null, "
                             f"got {self.increment_scale!r}")
        check_positive_fields(self, "controller.", (
            "e_n", "e_s", "delta0", "d", "period", "max_speed", "recover_settle_time", "recovery_speed",
            "recovery_angular_speed", "travel_budget", "stall_distance", "epsilon_floor",
            "epsilon_fraction", "stale_timeout", "stale_periods", "grasp_dN_limit", "grasp_dN_target",
            "grasp_min_force_fraction", "grasp_regulation_wait"))
        if not self.direction_min_chord >= 0:
            raise ValueError(f"controller.direction_min_chord must be >= 0 m, got {self.direction_min_chord}")
        if not 0 < self.alpha < 1:
            raise ValueError(f"controller.alpha must be in (0, 1), got {self.alpha}")
        if len(self.direction_G) != 3 or not np.linalg.norm(self.direction_G) > 0:
            raise ValueError("controller.direction_G must be a non-zero 3-vector")
        if not 0 <= self.direction_adaptation <= 1:
            raise ValueError("controller.direction_adaptation must be in [0, 1]")
        if not 0 < self.resume_fraction <= 1:
            raise ValueError("controller.resume_fraction must be in (0, 1]")


@dataclass
class ServoParams:
    """The continuous servo's gains and limits. The constraint bounds (e_n, e_s, δ0, d, α), ε, the
    preliminary direction r, the correspondence floor and the travel budget are the paper
    method's, in ``controller`` (TacManParams): both methods answer to the same §III limits."""

    period: float = 0.01
    """Control period, s: the sensor's rate (100 Hz)."""
    max_speed: float = 0.12
    """Cap on the pull speed along r, m/s. Measured (`tacman-drake sweep NAME --method servo --set
    servo.max_speed=0.12,0.2 --stop_on_success`; docs/limits.md, checked by
    tests/test_door_slip.py): at 0.2 the drawer opens in 2.0 s instead of 2.8, but the
    vertical-bar door revolute_1 slips 1.42 mm (1.27 at 0.12), and the playboards pb3_1 / pb4_0
    gain 0.6 / 1.3 s with ΔN up to 1.30 / 1.22 mm (1.21 / 1.19 at 0.12; α·e_n = 1.2 mm)."""
    latency_ticks: int = 0
    """Look-ahead of the stop, ticks: a constraint rising fast enough to reach its bound within
    this many ticks stops the pull now (0: only one at its bound). Measured during development: 2
    ticks (the sensor's sample and the command's differential-IK period) cut the gel's overshoot at
    the drawer's end stop, but its false stops on the doors' jittery ratio slowed revolute_0–5 by
    0.3–0.5 s and steered revolute_1's arm into its wrist singularity (reach_limit at 43°); 0 opens
    all six."""
    max_turn_rate: float = 0.6
    """Cap on the rate at which the handle turns, rad/s: on a path of curvature κ (the handle's
    measured rotation per distance travelled) the pull speed is at most max_turn_rate/κ. A turning
    contact lags the feedback by its rate over K_R and slips a little with it (during development,
    before the other limits here, 0.2 m-radius doors at 1 rad/s slipped 1.0–1.7 mm)."""
    max_acceleration: float = 0.8
    """Cap on the change of the pull speed, m/s²: the handle's inertia must be accelerated through
    the gel's shear, so a step in speed would read as deviation."""
    speed_time_constant: float = 0.1
    """The speed follows its scheduled value through a first-order lag of this time constant, s
    (besides the acceleration cap): a contact reading that flickers must not shake the handle."""
    schedule_start: float = 0.5
    """The speed starts to fall when the nearest constraint has used this fraction of the margin
    between its level at calibration (C_1) and its α-bound."""
    max_calibrated_level: float = 0.9
    """A calibrated level counts as at most this fraction of its α-bound (a grasp squeezed nearly to
    the bound still leaves the schedule a margin to work in)."""
    back_off: float = 0.0
    """Past the α-bound the pull may reverse, at most this fraction of max_speed (0: it only stops).
    Reversing relieves a pull that overloads the shear, but when the bound is reached by the
    handle's roll (ΔN edge-loading) it pushes the handle back into its closed stop: during
    development 0.25 lost the bottom-hinged door's contact at 1.1 s."""
    lead_band: float = 0.5e-3
    """m: when the handle leads G along r (the pull's shear reversed: a door swinging on by its
    own inertia or weight), G takes on the handle's measured speed in proportion to the lead,
    all of it from this lead on. A switch to the handle's speed at any lead (until this field
    existed) made a relay of the loop wherever the lead changes sign from one frame to the
    next: at 25 Hz on the left door G alternately followed the handle at 70 mm/s and held, the
    pull's shear swung ±3 mm, and the contact slipped 3.8 mm (12.3 mm at e14c284; 0.67 mm with
    the band, `tacman-drake run cabinet_left --method servo --set sensor.period=0.04
    --stop_on_success`)."""
    rotation_gain: float = 10.0
    """K_R, 1/s: rate at which the contact's rotation error is taken out (at most
    ``rotation_gain_delay`` over the loop delay)."""
    rotation_gain_delay: float = 1.0
    """Cap on K_R·D, rad (D the loop delay the frames' stamps show: their mean age on arrival plus
    half the interval between new frames). The rotation loop is an integrator behind a delay,
    K_R·e^(−sD)/s, with phase margin π/2 − K_R·D: 1.0 leaves 33°. Ideal sensor (D = 15 ms): no
    cap; digit (D ≈ 46 ms): no cap; gelsight_mini (D ≈ 106 ms, the two pads' cameras
    unsynchronised): 9.4/s. History: before e14c284 and f12917c, at K_R = 10 on the
    gelsight_mini playboards the contact's rotation error rang and six of 16 lost the contact at
    path bends, and the cap was set to 0.5 (4.7/s). At f12917c that cap left the servo over 1.5×
    its ideal time on six of the 24 gelsight_mini objects (1.51–1.65×): ΔN, from a 1–2.5°
    rotation error at the path's bends, held the pull back. At 1.0 those six take 1.30–1.44×
    (``tacman-drake run pb3_1 --method servo --perturb sensor_profile=gelsight_mini --set
    servo.rotation_gain_delay=V --stop_on_success``, V = 0.5, 0.8, 1.0: 14.85, 13.15, 12.9 s against
    9.0 s ideal); the whole robust suite's delayed rows were rerun with it (robustness.md). The
    translation gain is not capped: K_t = 5 lost four of the seven (a bend's cross error grows
    faster than the slower loop takes it out)."""
    translation_gain: float = 10.0
    """K_t, 1/s: rate at which the translation error across the pull is taken out."""
    delay_window: float = 0.2
    """s: time constant of the running means of the frames' age on arrival and of the interval
    between new frames, from which the loop delay is read."""
    velocity_window: float = 0.08
    """Window over which the handle's velocity (X_WG*'s rate) is estimated, s."""
    velocity_window_delays: float = 4.0
    """The velocity window is at least this many loop delays (as the frames' stamps show them;
    ideal sensor: 15 ms, so 0.06 s < velocity_window), at most 0.5 s."""
    direction_time_constant: float = 0.05
    """Time constant with which r follows the handle's measured direction of motion, s."""
    min_direction_speed: float = 0.01
    """m/s: the handle's measured direction steers r at the full rate (``direction_time_constant``)
    while it moves faster than this, at a rate falling linearly to zero at half of it, and not
    below (its direction is the tracker's noise there). Until the ramp (a step at this speed),
    a pull started off the path crept below it and was never steered: `off_axis_door` (24°
    off its tangent) took 8.9 s against 3.7 s with the ramp, and on the robust suite's
    `direction_30deg` row pb2_0, pb3_2, pb3_3 and pb4_0 reached their time caps at 593701d
    (at f12917c they succeed at 1.07–1.85× their unperturbed time: `tacman-drake eval --suite
    robust --methods servo --rows direction_30deg`)."""
    max_angular_speed: float = 1.5
    """Cap on the commanded angular speed of G, rad/s."""
    feedforward_rotation: bool = True
    """Turn G with its own pull at the path's measured curvature, ω = κ·v (False: feedback only)."""
    curvature_distance: float = 5.0e-3
    """m: κ, the path's rotation per distance travelled (rad/m), is measured over the handle's
    last this much of travel (X_WG*'s newest frame against the newest one at least this far from
    it within the last ``VELOCITY_HORIZON``), and held while it has not moved that far: a handle
    that stops keeps its path's curvature, and over 5 mm a rotation noise of 1 mrad (0.02 mm of
    marker noise across a 20 mm pad) is 0.2 rad/m of κ, a tenth of a 0.5 m door's."""
    stop_window: float = 1.0
    """``handle_stopped`` when X_WG* moved less than stop_distance over this time, s."""
    stop_distance: float = 2.0e-3
    """m."""
    start_distance: float = 5.0e-3
    """The handle counts as moving once X_WG* is this far from its start, m."""
    start_timeout: float = 3.0
    """``handle_stopped`` also when the handle has not moved start_distance this long after the pull
    began, s."""
    reach_error: float = 0.01
    """``reach_limit`` when G lags its command by more than this, m, …"""
    reach_angle: float = 0.08
    """… or this, rad, …"""
    reach_time: float = 0.3
    """… for this long, s."""
    joint_centering_gain: Optional[float] = 0.5
    """The arm's null-space pull towards its nominal posture while the servo drives it, 1/s (the
    station's ``arm.joint_centering_gain``, 0.05 by default, suits the quasi-static method's 30–90 s
    episodes); None keeps the station's. A 5 s door leaves a 0.05/s centring no time to act: the
    redundancy drifted and revolute_14's wrist (J6) reached its −2.23 rad limit at 54°
    (reach_limit); at 0.5 it opens."""
    articulation_spacing: float = 2.0e-3
    """A new X_WG* sample for the articulation fit every this much travel, m."""
    articulation_max_samples: int = 600
    """Most X_WG* samples the articulation fit keeps; when full, every other one is dropped
    (the spacing doubles)."""

    def validate(self) -> None:
        check_positive_fields(self, "servo.", (
                                        "period", "delay_window", "velocity_window_delays", "max_speed",
                                        "max_turn_rate", "max_acceleration", "speed_time_constant",
                                        "rotation_gain", "rotation_gain_delay", "translation_gain",
                                        "lead_band", "velocity_window", "direction_time_constant",
                                        "min_direction_speed", "max_angular_speed", "curvature_distance",
                                        "stop_window", "stop_distance", "start_distance", "start_timeout",
                                        "reach_error", "reach_angle", "reach_time", "articulation_spacing"))
        if not 0 <= self.schedule_start < 1:
            raise ValueError(f"servo.schedule_start must be in [0, 1), got {self.schedule_start}")
        if not 0 <= self.max_calibrated_level < 1:
            raise ValueError(f"servo.max_calibrated_level must be in [0, 1), got {self.max_calibrated_level}")
        if not 0 <= self.back_off <= 1:
            raise ValueError(f"servo.back_off must be in [0, 1], got {self.back_off}")
        if not self.latency_ticks >= 0:
            raise ValueError("servo.latency_ticks must be >= 0")
        if self.joint_centering_gain is not None and not self.joint_centering_gain >= 0:
            raise ValueError("servo.joint_centering_gain must be >= 0 or null, "
                             f"got {self.joint_centering_gain}")
        if not self.articulation_max_samples >= 5:
            raise ValueError("servo.articulation_max_samples must be >= 5")
        if self.velocity_window < self.period:
            raise ValueError("servo.velocity_window must be at least one period")
