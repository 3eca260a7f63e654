"""The one home of the failsafes: what triggers each, what it does, and which wins.

Precedence (highest first; the highest active failsafe decides the action, see docs/failsafes.md):

    terminate > crash > estimator > mocap > battery > geofence > gcs_link > offboard > manual

Every detector here is pure: it sees `FailsafeInputs` stamped with t_us and keeps only the times
its condition started. The commander applies the decided action (mode change, termination) and
reports it (Event, CommanderStatus.failsafe).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from autopilot.commander_api import Severity
from autopilot.guidance.fence import ArenaFence
from autopilot.nav_state import NavState
from autopilot.params import ParamGroup, ParamSpec
from flightcore.modes import FlightMode

if TYPE_CHECKING:
    from autopilot.commander.registry import ModeRegistry

FAILSAFE_PARAMS = ParamGroup(
    ParamSpec("COM_DL_LOSS_T", 10.0, 1.0, 300.0, "s", "GCS heartbeat loss before hold"),
    ParamSpec("COM_DL_LAND_T", 20.0, 0.0, 600.0, "s", "Further GCS loss before landing"),
    ParamSpec("COM_OF_LOSS_T", 1.0, 0.1, 60.0, "s", "Offboard setpoint loss timeout"),
    ParamSpec("COM_OBL_ACT", 0.0, 0.0, 1.0, "enum", "Offboard loss action: 0 hold, 1 land"),
    ParamSpec("COM_RC_LOSS_T", 0.5, 0.1, 60.0, "s", "Manual stick loss timeout (MANUAL/STAB)"),
    ParamSpec("COM_MOCAP_LOSS_T", 0.5, 0.05, 10.0, "s", "No mocap fused this long: hold"),
    ParamSpec("COM_MOCAP_LAND_T", 5.0, 0.1, 60.0, "s", "No mocap fused this long: land"),
    ParamSpec("COM_EKF_T", 1.0, 0.0, 10.0, "s", "Estimator unhealthy this long: land"),
    ParamSpec("COM_TILT_MAX", 60.0, 10.0, 180.0, "deg", "Tilt beyond this counts as a crash"),
    ParamSpec("COM_TILT_T", 0.2, 0.0, 5.0, "s", "Tilt held this long: terminate"),
    ParamSpec("COM_IMPACT_ACC", 50.0, 10.0, 500.0, "m/s2", "Acceleration beyond this: an impact"),
    ParamSpec("COM_DIVERGE_M", 6.0, 1.0, 1000.0, "m", "Estimate this far past the fence: diverged"),
    ParamSpec("COM_DIVERGE_V", 8.0, 1.0, 100.0, "m/s", "Estimated speed beyond this: diverged"),
    ParamSpec("BAT_N_CELLS", 2.0, 0.0, 12.0, "count", "Battery cells in series (0: no monitoring)"),
    ParamSpec("BAT_LOW_V", 3.6, 2.5, 4.3, "V", "Cell voltage for the return failsafe"),
    ParamSpec("BAT_CRIT_V", 3.4, 2.5, 4.3, "V", "Cell voltage for the land failsafe"),
    ParamSpec("BAT_FS_T", 2.0, 0.0, 30.0, "s", "Battery below a threshold this long"),
    ParamSpec("GF_RADIUS", 6.0, 0.5, 100.0, "m", "Arena fence radius about the origin"),
    ParamSpec("GF_MAX_ALT", 6.0, 0.5, 100.0, "m", "Arena fence height above the floor"),
    ParamSpec("GF_MARGIN", 0.5, 0.0, 3.0, "m", "Fence breached this far inside the wall"),
)

# Highest precedence first.
PRECEDENCE = (
    "terminate",
    "crash",
    "estimator",
    "mocap",
    "battery",
    "geofence",
    "gcs_link",
    "offboard",
    "manual",
)


# An estimate older than this (s) at a step is stale: a few IMU periods of slack for an estimator
# that runs a little behind the loop, none for one that stopped.
NAV_STALE_S = 0.1


class FailsafeAction(enum.IntEnum):
    """What a failsafe asks, mildest first. LAND_BLIND descends on velocity alone."""

    NONE = 0
    HOLD = 1
    RETURN = 2
    LAND = 3
    LAND_BLIND = 4
    TERMINATE = 5

    @property
    def mode(self) -> FlightMode | None:
        """The flight mode that carries the action out (None: termination / nothing)."""
        return {
            FailsafeAction.HOLD: FlightMode.HOLD,
            FailsafeAction.RETURN: FlightMode.RETURN,
            FailsafeAction.LAND: FlightMode.LAND,
            FailsafeAction.LAND_BLIND: FlightMode.LAND,
        }.get(self)


@dataclass(frozen=True, slots=True)
class FailsafeConfig:
    """FAILSAFE_PARAMS in SI units (s, rad, V per cell, m). No defaults here: build it with
    from_params (FAILSAFE_PARAMS.defaults() for the declared ones)."""

    link_loss_s: float
    link_land_s: float
    offboard_loss_s: float
    offboard_loss_land: bool
    manual_loss_s: float
    mocap_loss_s: float
    mocap_land_s: float
    ekf_s: float
    tilt_max_rad: float
    tilt_s: float
    impact_mps2: float
    diverge_m: float
    diverge_mps: float
    n_cells: int
    low_cell_v: float
    crit_cell_v: float
    battery_s: float
    fence_radius_m: float
    fence_alt_m: float
    fence_margin_m: float

    @classmethod
    def from_params(cls, p: Mapping[str, float]) -> FailsafeConfig:
        return cls(
            link_loss_s=p["COM_DL_LOSS_T"],
            link_land_s=p["COM_DL_LAND_T"],
            offboard_loss_s=p["COM_OF_LOSS_T"],
            offboard_loss_land=p["COM_OBL_ACT"] >= 0.5,
            manual_loss_s=p["COM_RC_LOSS_T"],
            mocap_loss_s=p["COM_MOCAP_LOSS_T"],
            mocap_land_s=p["COM_MOCAP_LAND_T"],
            ekf_s=p["COM_EKF_T"],
            tilt_max_rad=math.radians(p["COM_TILT_MAX"]),
            tilt_s=p["COM_TILT_T"],
            impact_mps2=p["COM_IMPACT_ACC"],
            diverge_m=p["COM_DIVERGE_M"],
            diverge_mps=p["COM_DIVERGE_V"],
            n_cells=round(p["BAT_N_CELLS"]),
            low_cell_v=p["BAT_LOW_V"],
            crit_cell_v=p["BAT_CRIT_V"],
            battery_s=p["BAT_FS_T"],
            fence_radius_m=p["GF_RADIUS"],
            fence_alt_m=p["GF_MAX_ALT"],
            fence_margin_m=p["GF_MARGIN"],
        )


@dataclass(frozen=True, slots=True)
class FailsafeInputs:
    """What the failsafes look at, at one instant.

    gcs_last_t_us: last GCS heartbeat, None when no GCS was ever seen (no link-loss failsafe then).
    offboard_age_s, manual_age_s: since the last offboard setpoint / stick input (inf: never).
    battery_voltage_v: pack voltage, NaN when not measured.
    nav_age_s: how old the estimate is at t_us (0 when the commander's clock is nav.t_us).
    """

    t_us: int
    armed: bool
    mode: FlightMode
    nav: NavState
    battery_voltage_v: float
    gcs_last_t_us: int | None
    offboard_age_s: float
    manual_age_s: float
    terminate_requested: bool = False
    nav_age_s: float = 0.0


@dataclass(frozen=True, slots=True)
class ActiveFailsafe:
    """One failsafe whose condition holds. target_ned_m: where to hold (geofence), else None."""

    name: str
    action: FailsafeAction
    text: str  # <= 50 characters, for STATUSTEXT
    severity: Severity
    since_t_us: int
    target_ned_m: np.ndarray | None = None

    @property
    def rank(self) -> int:
        """0 is the highest precedence."""
        return PRECEDENCE.index(self.name)


def tilt_rad(q_ned_frd: np.ndarray) -> float:
    """Angle between the body down axis and NED down (rad), from a unit quaternion [w,x,y,z]."""
    _, x, y, _ = (float(v) for v in q_ned_frd)
    cos_tilt = 1.0 - 2.0 * (x * x + y * y)
    return math.acos(max(-1.0, min(1.0, cos_tilt)))


def fence_of(cfg: FailsafeConfig) -> ArenaFence:
    """The arena fence these parameters describe (guidance/fence.py: the one fence)."""
    return ArenaFence(cfg.fence_radius_m, cfg.fence_alt_m, cfg.fence_margin_m)


def fence_breach(pos_ned_m: np.ndarray, cfg: FailsafeConfig) -> bool:
    return fence_of(cfg).breached(pos_ned_m)


def fence_recovery_point(pos_ned_m: np.ndarray, cfg: FailsafeConfig) -> np.ndarray:
    """The nearest point a further margin inside the breach line: where to stop and hold."""
    return fence_of(cfg).clamped(pos_ned_m)


_TEXTS = {
    ("terminate", FailsafeAction.TERMINATE): "Failsafe: flight termination",
    ("crash", FailsafeAction.TERMINATE): "Failsafe: crash (tilt), motors off",
    ("estimator", FailsafeAction.LAND_BLIND): "Failsafe: estimator unhealthy, landing",
    ("mocap", FailsafeAction.HOLD): "Failsafe: mocap lost, holding",
    ("mocap", FailsafeAction.LAND): "Failsafe: mocap lost, landing",
    ("battery", FailsafeAction.RETURN): "Failsafe: battery low, returning",
    ("battery", FailsafeAction.LAND): "Failsafe: battery critical, landing",
    ("geofence", FailsafeAction.HOLD): "Failsafe: geofence breach, back inside",
    ("gcs_link", FailsafeAction.HOLD): "Failsafe: GCS link lost, holding",
    ("gcs_link", FailsafeAction.LAND): "Failsafe: GCS link lost, landing",
    ("offboard", FailsafeAction.HOLD): "Failsafe: offboard lost, holding",
    ("offboard", FailsafeAction.LAND): "Failsafe: offboard lost, landing",
    ("manual", FailsafeAction.HOLD): "Failsafe: manual input lost, holding",
}


class FailsafeMonitor:
    """Evaluates every failsafe condition each step and reports the active ones by precedence.
    modes: whose flags say which failsafes watch a mode (default: the vehicle's registry)."""

    def __init__(self, modes: ModeRegistry | None = None) -> None:
        if modes is None:
            # Here, not at the top: the commander package imports this module.
            from autopilot.commander.registry import MODES

            modes = MODES
        self._modes = modes
        self.reset()

    def reset(self) -> None:
        """Forget every condition and latch (on disarm)."""
        self._since: dict[str, int] = {}  # condition start t_us, persistence not yet elapsed too
        self._battery_latched = FailsafeAction.NONE
        self._battery_since_t_us = 0
        self._crash_latched_t_us: int | None = None
        self._crash_cause = ""
        self._fence_target: np.ndarray | None = None

    def _held_for(self, key: str, condition: bool, t_us: int, duration_s: float) -> int | None:
        """The start time of `condition` if it has held for duration_s, else None."""
        if not condition:
            self._since.pop(key, None)
            return None
        start = self._since.setdefault(key, t_us)
        return start if (t_us - start) * 1e-6 >= duration_s - 1e-9 else None

    def update(self, inp: FailsafeInputs, cfg: FailsafeConfig) -> list[ActiveFailsafe]:
        """The failsafes whose conditions hold at inp.t_us, highest precedence first."""
        t = inp.t_us
        found: list[tuple[str, FailsafeAction, int, np.ndarray | None]] = []
        if inp.terminate_requested:
            found.append(("terminate", FailsafeAction.TERMINATE, t, None))
        if not inp.armed:
            self.reset()
            return [self._active(*f) for f in found]
        nav = inp.nav

        if self._crash_latched_t_us is None:
            cause, crash_t_us = self._crash(nav, t, cfg)
            if cause:
                self._crash_latched_t_us, self._crash_cause = crash_t_us, cause
        if self._crash_latched_t_us is not None:
            found.append(("crash", FailsafeAction.TERMINATE, self._crash_latched_t_us, None))

        # An estimator that stops being healthy because mocap stopped is the mocap failsafe's
        # business (hold, then land on its own timeline): the estimator counts a stale mocap and
        # the position uncertainty it grows as unhealthy. A non-finite estimate always counts.
        finite = bool(
            np.all(np.isfinite(nav.pos_ned_m))
            and np.all(np.isfinite(nav.vel_ned_mps))
            and np.all(np.isfinite(nav.q_ned_frd))
        )
        mocap_fresh = nav.health.mocap_age_s <= cfg.mocap_loss_s
        flags = self._modes.flags(inp.mode)
        # Only modes that fly on the position estimate depend on it: a pilot in MANUAL,
        # STABILIZED or ALTCTL keeps the vehicle (the paper's data-collection flights).
        on_position = flags.needs_position
        estimator_bad = on_position and (not finite or (not nav.health.healthy and mocap_fresh))
        # An estimate that stopped advancing (no IMU samples) is stale in every mode: even
        # stick flight needs the attitude.
        estimator_bad = estimator_bad or inp.nav_age_s > NAV_STALE_S
        since = self._held_for("estimator", estimator_bad, t, cfg.ekf_s)
        if since is not None:
            found.append(("estimator", FailsafeAction.LAND_BLIND, since, None))

        age = nav.health.mocap_age_s
        if on_position and age > cfg.mocap_loss_s:
            action = FailsafeAction.LAND if age > cfg.mocap_land_s else FailsafeAction.HOLD
            lost_t = t - round((age - cfg.mocap_loss_s) * 1e6) if math.isfinite(age) else t
            found.append(("mocap", action, self._since.setdefault("mocap", lost_t), None))
        else:
            self._since.pop("mocap", None)

        self._update_battery(inp, cfg)
        if self._battery_latched is not FailsafeAction.NONE:
            found.append(("battery", self._battery_latched, self._battery_since_t_us, None))

        # A non-finite estimate is the estimator failsafe's; the fence needs a position to act.
        if np.all(np.isfinite(nav.pos_ned_m)) and fence_breach(nav.pos_ned_m, cfg):
            if self._fence_target is None:
                self._fence_target = fence_recovery_point(nav.pos_ned_m, cfg)
            since = self._since.setdefault("geofence", t)
            found.append(("geofence", FailsafeAction.HOLD, since, self._fence_target.copy()))
        else:
            self._since.pop("geofence", None)
            self._fence_target = None

        if inp.gcs_last_t_us is not None:
            silent_s = (t - inp.gcs_last_t_us) * 1e-6
            if silent_s > cfg.link_loss_s:
                late = silent_s > cfg.link_loss_s + cfg.link_land_s
                action = FailsafeAction.LAND if late else FailsafeAction.HOLD
                start = inp.gcs_last_t_us + int(cfg.link_loss_s * 1e6)
                found.append(("gcs_link", action, start, None))

        if flags.needs_offboard and inp.offboard_age_s > cfg.offboard_loss_s:
            action = FailsafeAction.LAND if cfg.offboard_loss_land else FailsafeAction.HOLD
            found.append(("offboard", action, t, None))

        if flags.needs_sticks and inp.manual_age_s > cfg.manual_loss_s:
            found.append(("manual", FailsafeAction.HOLD, t, None))

        active = [self._active(*f) for f in found]
        active.sort(key=lambda a: a.rank)
        return [
            replace(a, text=f"Failsafe: crash ({self._crash_cause}), motors off")
            if a.name == "crash"
            else a
            for a in active
        ]

    def _crash(self, nav: NavState, t: int, cfg: FailsafeConfig) -> tuple[str, int]:
        """A crash, and when it began: the vehicle tipped over (tilt held COM_TILT_T), hit
        something (an acceleration no flight makes), or its estimate ran away (far outside the
        arena, or faster than the vehicle flies) as it does once the helicopter lies wrecked.
        ("", t) when none."""
        tilted = tilt_rad(nav.q_ned_frd) > cfg.tilt_max_rad
        since = self._held_for("crash", tilted, t, cfg.tilt_s)
        if since is not None:
            return "tilt", since
        acc = np.asarray(nav.accel_ned_mps2, dtype=float)
        if np.all(np.isfinite(acc)) and float(np.linalg.norm(acc)) > cfg.impact_mps2:
            return "impact", t
        pos = np.asarray(nav.pos_ned_m, dtype=float)
        vel = np.asarray(nav.vel_ned_mps, dtype=float)
        if np.all(np.isfinite(pos)) and np.all(np.isfinite(vel)):
            away = max(math.hypot(pos[0], pos[1]) - cfg.fence_radius_m, -pos[2] - cfg.fence_alt_m)
            if away > cfg.diverge_m or float(np.linalg.norm(vel)) > cfg.diverge_mps:
                return "estimate diverged", t
        return "", t

    def _update_battery(self, inp: FailsafeInputs, cfg: FailsafeConfig) -> None:
        # Latched: a loaded pack recovers voltage when the load drops, which must not cancel a
        # return that is already under way.
        v = inp.battery_voltage_v
        if cfg.n_cells <= 0 or not math.isfinite(v):
            self._held_for("bat_low", False, inp.t_us, 0.0)
            self._held_for("bat_crit", False, inp.t_us, 0.0)
            return
        cell_v = v / cfg.n_cells
        crit = self._held_for("bat_crit", cell_v < cfg.crit_cell_v, inp.t_us, cfg.battery_s)
        low = self._held_for("bat_low", cell_v < cfg.low_cell_v, inp.t_us, cfg.battery_s)
        if crit is not None and self._battery_latched < FailsafeAction.LAND:
            self._battery_latched = FailsafeAction.LAND
            self._battery_since_t_us = crit
        elif low is not None and self._battery_latched < FailsafeAction.RETURN:
            self._battery_latched = FailsafeAction.RETURN
            self._battery_since_t_us = low

    @staticmethod
    def _active(
        name: str, action: FailsafeAction, since: int, target: np.ndarray | None
    ) -> ActiveFailsafe:
        severe = action >= FailsafeAction.LAND
        return ActiveFailsafe(
            name=name,
            action=action,
            text=_TEXTS[(name, action)],
            severity=Severity.CRITICAL if severe else Severity.WARNING,
            since_t_us=since,
            target_ned_m=target,
        )
