"""The evolved controller: a fixed-topology modular tanh network (De Nardi et al. 2006, Fig. 2).

One module per axis, laid out like a multiloop PID and with no coupling between axes:

| module        | inputs (waypoint task)  | inputs (velocity task) | output (demand)  |
|---------------|-------------------------|------------------------|------------------|
| longitudinal  | theta, q, u, dx         | theta, q, u, du        | servo_pitch      |
| lateral       | phi, p, v, dy           | phi, p, v, dv          | servo_roll       |
| vertical      | w, dz                   | v_z, dv_z              | collective       |
| yaw           | psi_err, r              | psi_err, r             | yaw              |

Each module: its inputs -> `hidden` tanh units (with bias) -> one tanh output unit (with bias).
Observation frames: phi, theta from the ZYX Euler angles; psi_err = psi - psi_ref wrapped to
(-pi, pi]; p q r body rates (FRD, rad/s); u v w the body (FRD) velocity (m/s); dx dy dz the
vector to the waypoint in body axes (m); du dv the body-axis velocity error (commanded - flown,
m/s); v_z and dv_z the NED down velocity and its error (m/s).

Outputs are the airframe-independent demand (autopilot.control.demand):
collective = 1 + COLLECTIVE_SPAN * tanh (thrust over hover thrust), yaw and both cyclics tanh
(-1..1). A small random genome therefore starts near hover with centred controls.

The genome is one flat float array, module after module (see NetworkLayout.slices). Everything
here works on batches: `forward(layout, genomes (P, G), obs (P, K, 12))` evaluates P genomes
on K observations each in one array program, and the single-vehicle controller runs the same
code (`apply_network`) with P = K = 1. Pure numpy: the vehicle loads a controller file as data.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from autopilot.control.batch import NavBatch, SetpointBatch
from autopilot.control.controller import Controller, ControllerBase
from autopilot.control.demand import DemandBatch, Saturation

CONTROLLER_FILE_FORMAT = "ultraswarm-neural-controller"
CONTROLLER_FILE_VERSION = 1
TASKS = ("waypoint", "velocity")
MODULES = ("longitudinal", "lateral", "vertical", "yaw")
# Demand order of forward()'s output columns.
DEMANDS = ("collective", "yaw", "servo_roll", "servo_pitch")
COLLECTIVE_SPAN = 0.5  # collective range 0.5 .. 1.5 of hover thrust
NEURAL_MIN_ALT_M = 0.5  # below this height above the floor the baseline flies

# The observation vector (12 wide); the last three differ per task.
OBSERVATION = {
    "waypoint": ("phi", "theta", "psi_err", "p", "q", "r", "u", "v", "w", "dx", "dy", "dz"),
    "velocity": ("phi", "theta", "psi_err", "p", "q", "r", "u", "v", "v_z", "du", "dv", "dv_z"),
}
_MODULE_INPUTS = {
    "waypoint": {
        "longitudinal": ("theta", "q", "u", "dx"),
        "lateral": ("phi", "p", "v", "dy"),
        "vertical": ("w", "dz"),
        "yaw": ("psi_err", "r"),
    },
    "velocity": {
        "longitudinal": ("theta", "q", "u", "du"),
        "lateral": ("phi", "p", "v", "dv"),
        "vertical": ("v_z", "dv_z"),
        "yaw": ("psi_err", "r"),
    },
}
_MODULE_OUTPUT = {"longitudinal": 3, "lateral": 2, "vertical": 0, "yaw": 1}  # index in DEMANDS


class ControllerFileError(ValueError):
    """A controller file that cannot be flown on this vehicle (the reason is in the text)."""


@dataclass(frozen=True, slots=True)
class ModuleSlice:
    """Where one module's weights sit in the flat genome and which observations it reads."""

    name: str
    inputs: tuple[int, ...]  # indices into the observation vector
    output: int  # index into DEMANDS
    start: int
    hidden: int

    @property
    def size(self) -> int:
        n_in = len(self.inputs)
        return self.hidden * (n_in + 1) + self.hidden + 1


@dataclass(frozen=True, slots=True)
class NetworkLayout:
    """The fixed topology: which task's inputs, and how many tanh units each module has."""

    task: str
    hidden: int = 3

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise ValueError(f"task {self.task!r}: expected one of {TASKS}")
        if not isinstance(self.hidden, int) or not 1 <= self.hidden <= 32:
            raise ValueError(f"hidden units per module must be an integer 1..32, got {self.hidden}")

    @property
    def observation(self) -> tuple[str, ...]:
        return OBSERVATION[self.task]

    @property
    def slices(self) -> tuple[ModuleSlice, ...]:
        return _slices(self.task, self.hidden)

    @property
    def genome_size(self) -> int:
        last = self.slices[-1]
        return last.start + last.size

    def slice_of(self, module: str) -> slice:
        """The genome positions of one module (for incremental evolution of the yaw module)."""
        for s in self.slices:
            if s.name == module:
                return slice(s.start, s.start + s.size)
        raise ValueError(f"no module {module!r}; modules are {MODULES}")

    def to_json(self) -> dict[str, Any]:
        return {
            "task": self.task,
            "hidden": self.hidden,
            "modules": {
                s.name: {
                    "inputs": [self.observation[i] for i in s.inputs],
                    "output": DEMANDS[s.output],
                }
                for s in self.slices
            },
            "observation": list(self.observation),
            "genome_size": self.genome_size,
        }


@functools.cache
def _slices(task: str, hidden: int) -> tuple[ModuleSlice, ...]:
    names = OBSERVATION[task]
    out, start = [], 0
    for module in MODULES:
        inputs = tuple(names.index(n) for n in _MODULE_INPUTS[task][module])
        s = ModuleSlice(module, inputs, _MODULE_OUTPUT[module], start, hidden)
        out.append(s)
        start += s.size
    return tuple(out)


@dataclass(frozen=True)
class NetworkWeights:
    """A batch of genomes laid out for the forward pass: every module's units side by side in
    block matrices whose off-module entries are zero (so the modules stay uncoupled):
    w1 (P, 1, 4H, 12), b1 (P, 1, 4H), w2 (P, 1, 4, 4H), b2 (P, 1, 4); the 1 broadcasts over
    each genome's observations."""

    w1: np.ndarray
    b1: np.ndarray
    w2: np.ndarray
    b2: np.ndarray


def network_weights(layout: NetworkLayout, genomes: np.ndarray) -> NetworkWeights:
    """Unpack genomes (P, G) once for many forward passes."""
    genomes = np.asarray(genomes, dtype=float)
    if genomes.ndim != 2 or genomes.shape[1] != layout.genome_size:
        raise ValueError(f"genomes must have shape (P, {layout.genome_size}), got {genomes.shape}")
    pop, h = genomes.shape[0], layout.hidden
    n_obs, n_units = len(layout.observation), len(MODULES) * layout.hidden
    w1 = np.zeros((pop, n_units, n_obs))
    b1 = np.zeros((pop, n_units))
    w2 = np.zeros((pop, len(DEMANDS), n_units))
    b2 = np.zeros((pop, len(DEMANDS)))
    for m, s in enumerate(layout.slices):
        n_in = len(s.inputs)
        g = genomes[:, s.start : s.start + s.size]
        units = slice(m * h, (m + 1) * h)
        w1[:, units, list(s.inputs)] = g[:, : h * n_in].reshape(pop, h, n_in)
        b1[:, units] = g[:, h * n_in : h * (n_in + 1)]
        w2[:, s.output, units] = g[:, h * (n_in + 1) : h * (n_in + 2)]
        b2[:, s.output] = g[:, -1]
    return NetworkWeights(w1[:, None], b1[:, None], w2[:, None], b2[:, None])


def apply_network(weights: NetworkWeights, obs: np.ndarray) -> np.ndarray:
    """Demands (P, K, 4) for observations (P, K, 12): two matrix products and two tanh."""
    hidden = np.tanh(np.matmul(weights.w1, obs[..., None])[..., 0] + weights.b1)
    out = np.tanh(np.matmul(weights.w2, hidden[..., None])[..., 0] + weights.b2)
    out[..., 0] = 1.0 + COLLECTIVE_SPAN * out[..., 0]
    return out


def forward(layout: NetworkLayout, genomes: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """Demands (P, K, 4) in DEMANDS order for genomes (P, G) on observations (P, K, 12).

    One array program for the whole batch; P = K = 1 is the single vehicle."""
    obs = np.asarray(obs, dtype=float)
    if obs.ndim != 3 or obs.shape[0] != len(genomes) or obs.shape[-1] != len(layout.observation):
        raise ValueError(f"observations must have shape (P={len(genomes)}, K, 12), got {obs.shape}")
    return apply_network(network_weights(layout, genomes), obs)


def _rotmat_from_euler(euler_rad: np.ndarray) -> np.ndarray:
    """R_ned_frd (..., 3, 3) of ZYX Euler angles (..., 3)."""
    phi, theta, psi = euler_rad[..., 0], euler_rad[..., 1], euler_rad[..., 2]
    cf, sf, ct, st, cp, sp = (
        np.cos(phi),
        np.sin(phi),
        np.cos(theta),
        np.sin(theta),
        np.cos(psi),
        np.sin(psi),
    )
    r = np.empty((*euler_rad.shape[:-1], 3, 3))
    r[..., 0, 0] = ct * cp
    r[..., 0, 1] = sf * st * cp - cf * sp
    r[..., 0, 2] = cf * st * cp + sf * sp
    r[..., 1, 0] = ct * sp
    r[..., 1, 1] = sf * st * sp + cf * cp
    r[..., 1, 2] = cf * st * sp - sf * cp
    r[..., 2, 0] = -st
    r[..., 2, 1] = sf * ct
    r[..., 2, 2] = cf * ct
    return r


def observe(
    task: str,
    euler_rad: ArrayLike,
    omega_frd_radps: ArrayLike,
    vel_ned_mps: ArrayLike,
    pos_ned_m: ArrayLike,
    target_ned: ArrayLike,
    yaw_ref_rad: ArrayLike,
    r_ned_frd: np.ndarray | None = None,
) -> np.ndarray:
    """The observation vector (..., 12) of the task, on arrays with any leading shape.

    target_ned: the waypoint (NED, m) for the waypoint task, the commanded velocity (NED, m/s)
    for the velocity task. yaw_ref_rad: the heading the yaw module holds. r_ned_frd: the
    attitude's rotation matrix (..., 3, 3) where the caller has it (else made from euler_rad)."""
    euler = np.asarray(euler_rad, dtype=float)
    r = _rotmat_from_euler(euler) if r_ned_frd is None else r_ned_frd
    r_t = np.swapaxes(r, -1, -2)  # NED -> FRD
    vel = np.asarray(vel_ned_mps, dtype=float)
    target = np.asarray(target_ned, dtype=float)
    v_body = (r_t @ vel[..., None])[..., 0]
    psi_err = (
        np.remainder(euler[..., 2] - np.asarray(yaw_ref_rad) + math.pi, 2.0 * math.pi) - math.pi
    )
    obs = np.empty((*np.broadcast_shapes(euler.shape, vel.shape, target.shape)[:-1], 12))
    obs[..., 0:2] = euler[..., 0:2]
    obs[..., 2] = psi_err
    obs[..., 3:6] = np.asarray(omega_frd_radps)
    obs[..., 6:9] = v_body
    if task == "waypoint":
        delta = (r_t @ (target - np.asarray(pos_ned_m, dtype=float))[..., None])[..., 0]
        obs[..., 9:12] = delta
    elif task == "velocity":
        obs[..., 8] = vel[..., 2]
        dv_body = (r_t @ (target - vel)[..., None])[..., 0]
        obs[..., 9:11] = dv_body[..., 0:2]
        obs[..., 11] = target[..., 2] - vel[..., 2]
    else:
        raise ValueError(f"task {task!r}: expected one of {TASKS}")
    return obs


@dataclass(frozen=True)
class NeuralNetwork:
    """One evolved network: its layout and genome."""

    layout: NetworkLayout
    genome: np.ndarray
    _weights: NetworkWeights = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        g = np.asarray(self.genome, dtype=float)
        if g.shape != (self.layout.genome_size,) or not np.all(np.isfinite(g)):
            raise ValueError(
                f"genome must be {self.layout.genome_size} finite numbers for layout "
                f"{self.layout.task}/{self.layout.hidden}, got shape {g.shape}"
            )
        object.__setattr__(self, "genome", g)
        object.__setattr__(self, "_weights", network_weights(self.layout, g[None, :]))

    def demand(self, obs: np.ndarray) -> np.ndarray:
        """Demands (4,) in DEMANDS order for one observation (12,): forward() with P = 1."""
        return apply_network(self._weights, np.asarray(obs, dtype=float)[None, None, :])[0, 0]


@dataclass(frozen=True)
class ControllerFile:
    """What controller.json holds: a network per task, the airframe it was designed for and the
    data it was designed from."""

    airframe: str
    networks: dict[str, NeuralNetwork]
    provenance: dict[str, Any] = field(default_factory=dict)
    version: int = CONTROLLER_FILE_VERSION

    def to_json(self) -> dict[str, Any]:
        return {
            "format": CONTROLLER_FILE_FORMAT,
            "version": self.version,
            "airframe": self.airframe,
            "demands": list(DEMANDS),
            "collective_span": COLLECTIVE_SPAN,
            "networks": {
                task: {"layout": net.layout.to_json(), "weights": net.genome.tolist()}
                for task, net in self.networks.items()
            },
            "provenance": self.provenance,
        }

    def dumps(self) -> str:
        return json.dumps(self.to_json(), indent=1)


def parse_controller_file(text: str, airframe: str) -> ControllerFile:
    """The controller file's content, checked for flying on `airframe`.

    Raises ControllerFileError naming what is wrong: not JSON, another format or version,
    another airframe, an unknown task, or a layout the genome does not fit."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ControllerFileError(f"controller file is not JSON: {exc}") from exc
    if not isinstance(doc, dict) or doc.get("format") != CONTROLLER_FILE_FORMAT:
        raise ControllerFileError(
            f"not a controller file (format must be {CONTROLLER_FILE_FORMAT!r})"
        )
    if doc.get("version") != CONTROLLER_FILE_VERSION:
        raise ControllerFileError(
            f"controller file version {doc.get('version')!r}; this autopilot reads version "
            f"{CONTROLLER_FILE_VERSION}"
        )
    if doc.get("airframe") != airframe:
        raise ControllerFileError(
            f"controller designed for airframe {doc.get('airframe')!r}, "
            f"this vehicle is {airframe!r}"
        )
    if (
        list(doc.get("demands", [])) != list(DEMANDS)
        or doc.get("collective_span") != COLLECTIVE_SPAN
    ):
        raise ControllerFileError(
            f"controller outputs {doc.get('demands')!r} (collective span "
            f"{doc.get('collective_span')!r}); this autopilot expects {list(DEMANDS)} "
            f"(span {COLLECTIVE_SPAN})"
        )
    nets_doc = doc.get("networks")
    if not isinstance(nets_doc, dict) or not nets_doc:
        raise ControllerFileError("controller file holds no networks")
    networks = {}
    for task, entry in nets_doc.items():
        if task not in TASKS:
            raise ControllerFileError(f"network for unknown task {task!r}; tasks are {TASKS}")
        try:
            lay = entry["layout"]
            layout = NetworkLayout(task=lay["task"], hidden=lay["hidden"])
            if lay["task"] != task:
                raise ValueError(f"layout is for task {lay['task']!r}")
            expected = layout.to_json()
            for key in ("modules", "observation", "genome_size"):
                if lay.get(key) != expected[key]:
                    raise ValueError(
                        f"layout {key} {lay.get(key)!r} differs from {expected[key]!r}"
                    )
            networks[task] = NeuralNetwork(layout, np.asarray(entry["weights"], dtype=float))
        except (KeyError, TypeError, ValueError) as exc:
            raise ControllerFileError(f"network {task!r}: wrong layout: {exc}") from exc
    provenance = doc.get("provenance", {})
    return ControllerFile(airframe, networks, provenance if isinstance(provenance, dict) else {})


class NeuralController(ControllerBase):
    """The evolved networks as the autopilot's Controller, for N rows (vehicles) flying the
    same file: demands out, the airframe's mixer after it (autopilot.control.chain).

    A row whose setpoint is a full position (every component finite) is flown by the waypoint
    network, a velocity setpoint by the velocity network; anything else (manual and stabilised
    flight, altitude-only setpoints, idle, or a task the file has no network for) by the
    fallback, the baseline controller, so modes and failsafes behave as before. Below
    NEURAL_MIN_ALT_M above the arena floor (NED z = 0) the fallback flies too: the networks were
    evolved in free flight, never with ground contact, so lift-off and touch-down stay with the
    baseline. The heading held is the setpoint's yaw, else the heading when the network took
    over. The fallback is stepped only in steps where some row needs it, so a lone vehicle hands
    back to the baseline in the state it left it (rows of a mixed batch keep it stepping).
    """

    def __init__(
        self, controller: ControllerFile, params: Mapping[str, float], fallback: Controller
    ) -> None:
        self.file = controller
        self._fallback = fallback
        self.n = fallback.n
        self._weights = {t: net._weights for t, net in controller.networks.items()}
        self._yaw_hold = np.full(self.n, math.nan)
        self._active = np.full(self.n, "", dtype=object)  # the task each row's network flew

    @property
    def active_task(self) -> str | None:
        """The task whose network flew row 0's last step (None: the fallback did)."""
        return self._active[0] or None

    def reset(self, rows: np.ndarray | None = None) -> None:
        mask = np.ones(self.n, dtype=bool) if rows is None else np.asarray(rows, dtype=bool)
        self._fallback.reset(rows)
        self._yaw_hold[mask] = math.nan
        self._active[mask] = ""

    def report_saturation(self, saturation: Saturation) -> None:
        self._fallback.report_saturation(saturation)

    def _tasks(self, sp: SetpointBatch, nav: NavBatch) -> np.ndarray:
        """Per row the task its network flies now ("" for the fallback)."""
        pos_ok = np.all(np.isfinite(sp.pos_ned_m), axis=1)
        vel_ok = np.all(np.isfinite(sp.vel_ned_mps), axis=1)
        task = np.where(pos_ok, "waypoint", np.where(vel_ok, "velocity", "")).astype(object)
        known = np.isin(task, list(self.file.networks))
        flying = -nav.pos_ned_m[:, 2] >= NEURAL_MIN_ALT_M
        return np.where(known & flying & ~sp.idle, task, "")

    def update_batch(
        self, setpoints: SetpointBatch, nav: NavBatch, dt_s: float | np.ndarray
    ) -> DemandBatch:
        task = self._tasks(setpoints, nav)
        net = task != ""
        out = np.empty((self.n, 4))
        if not net.all():
            fb = self._fallback.update_batch(setpoints, nav, dt_s)
            out[:] = np.stack([fb.collective, fb.yaw, fb.roll_cyclic, fb.pitch_cyclic], axis=1)
        took_over = net & (self._active == "")
        self._yaw_hold[took_over] = nav.euler_rad[took_over, 2]
        self._yaw_hold[~net] = math.nan
        yaw_ref = np.where(np.isfinite(setpoints.yaw_rad), setpoints.yaw_rad, self._yaw_hold)
        for name in self.file.networks:
            rows = task == name
            if not rows.any():
                continue
            target = setpoints.pos_ned_m if name == "waypoint" else setpoints.vel_ned_mps
            obs = observe(
                name,
                nav.euler_rad[rows],
                nav.omega_frd_radps[rows],
                nav.vel_ned_mps[rows],
                nav.pos_ned_m[rows],
                target[rows],
                yaw_ref[rows],
            )
            out[rows] = apply_network(self._weights[name], obs[None])[0]
        self._active = task
        return DemandBatch.from_array(out)
