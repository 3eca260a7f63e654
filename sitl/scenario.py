"""Scenario files: what a SITL run flies with (TOML).

    [world]
    physics_hz = 400          # JSBSim rate
    frame_hz = 100            # HAL frames (IMU) per second, a divisor of physics_hz
    seed = 1
    wind_ned_mps = [0.0, 0.0, 0.0]
    turbulence = 0.0

    [sensors]
    preset = "mpu6000"        # or "memsense"

    [link]                    # tracking-relay radio link
    loss = 0.0                # probability a relay packet is lost
    delay_ms = 0.0
    neighbor_loss = 0.3       # the neighbour lists alone (default: as loss / delay_ms)
    neighbor_delay_ms = 200.0

    [gcs_link]                # the vehicle <-> GCS links, both directions (sitl/gcs_link.py)
    loss = 0.0
    delay_ms = 0.0
    jitter_ms = 0.0
    [[gcs_link.vehicle]]      # overrides for one vehicle
    sysid = 1
    loss = 0.3

    [[vehicle]]               # one table per helicopter; sysid 1..N when omitted
    airframe = "coax"
    start_ned_m = [0.0, 0.0, 0.0]
    yaw_deg = 0.0

    [[event]]                 # things the world does to a vehicle at a sim time
    kind = "mocap_blackout"   # the relay's radio link to `sysid` is silent from start_s to end_s
                              # ("mocap_occlusion": the cameras do not see `sysid`: no own pose,
                              # and its neighbours lose it too; "gcs_outage": its GCS link is
                              # down both ways)
    sysid = 1
    start_s = 20.0
    end_s = 30.0

    [arena]                   # the flying volume (default: the 12 m mocap arena, 6 m high)
    radius_m = 6.0            # its cylinder about the origin: the world's crash detector
    height_m = 6.0            # ("left-arena"), the vehicles' fence (GF_RADIUS, GF_MAX_ALT) and
                              # the inside_arena criterion; an outdoor field for a 60-size
                              # machine is bigger (sitl/scenarios/xcell_*.toml)

    [hal]                     # how the world reaches the autopilots
    link = "udp"              # or "firmware": through the MCU firmware's host build and a
                              # pty, the autopilot on its serial HAL (sitl/firmware_link.py)

    [mocap]                   # where the relay's poses come from
    feed = "simulated"        # or "natnet": the simulated captures through an emulated
    bodies = "bodies.toml"    # NatNet server and libmotioncapture (sitl/mocap/client.py);
                              # the bodies file, relative to this file

`[flight]` and `[[criterion]]` belong to the regression runner (ultraswarm/regress.py): the world
keeps them as they are.

A bad file gets a ScenarioError naming the file and the field.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

from sitl.gcs_link import LinkFaults

ARENA_RADIUS_M = 6.0
ARENA_HEIGHT_M = 6.0
MAX_SYSID = 250


class ScenarioError(ValueError):
    pass


@dataclass(frozen=True, slots=True)
class VehicleSpec:
    sysid: int
    airframe: str = "coax"
    start_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_deg: float = 0.0
    variation_seed: int | None = None  # None: seeded from the world seed and sysid
    nominal: bool = False  # True: the base model without per-airframe variation
    controller: str | None = None  # an evolved controller file this vehicle's autopilot flies


WORLD_EVENT_KINDS = ("mocap_blackout", "mocap_occlusion", "gcs_outage")
HAL_LINKS = ("udp", "firmware")
MOCAP_FEEDS = ("simulated", "natnet")


@dataclass(frozen=True, slots=True)
class WorldEvent:
    kind: str
    sysid: int
    start_s: float
    end_s: float


@dataclass(frozen=True, slots=True)
class Scenario:
    name: str = "default"
    physics_hz: float = 400.0
    frame_hz: float = 100.0
    seed: int = 1
    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: float = 0.0
    sensor_preset: str = "mpu6000"
    battery_soc: float = 1.0  # state of charge at power-on
    link_loss: float = 0.0
    link_delay_ms: float = 0.0
    neighbor_loss: float | None = None  # None: as link_loss
    neighbor_delay_ms: float | None = None  # None: as link_delay_ms
    gcs_link: LinkFaults = field(default_factory=LinkFaults)  # every vehicle's GCS link
    gcs_link_overrides: tuple[tuple[int, LinkFaults], ...] = ()  # (sysid, faults)
    vehicles: tuple[VehicleSpec, ...] = field(default_factory=lambda: (VehicleSpec(1),))
    events: tuple[WorldEvent, ...] = ()
    hal_link: str = "udp"
    mocap_feed: str = "simulated"
    mocap_bodies: str = ""  # the bodies file of a natnet feed (a path)
    arena_radius_m: float = ARENA_RADIUS_M
    arena_height_m: float = ARENA_HEIGHT_M
    flight: dict[str, Any] = field(default_factory=dict)  # for the regression runner
    criteria: tuple[dict[str, Any], ...] = ()  # for the regression runner

    @property
    def physics_per_frame(self) -> int:
        return round(self.physics_hz / self.frame_hz)

    def gcs_link_faults(self) -> dict[int, LinkFaults]:
        """Each vehicle's GCS link faults (its override or the default, with its outages);
        only vehicles whose link is faulty at all."""
        overrides = dict(self.gcs_link_overrides)
        out = {}
        for v in self.vehicles:
            outages = tuple(
                (e.start_s, e.end_s)
                for e in self.events
                if e.kind == "gcs_outage" and e.sysid == v.sysid
            )
            f = replace(overrides.get(v.sysid, self.gcs_link), outages=outages)
            if f.faulty:
                out[v.sysid] = f
        return out

    def with_vehicles(self, count: int, spacing_m: float = 1.5) -> Scenario:
        """The same world with `count` helicopters on a square grid about the arena centre,
        `spacing_m` apart (closer when that many do not fit inside the arena)."""
        if not 1 <= count <= MAX_SYSID:
            raise ScenarioError(f"vehicles: {count} is not in 1..{MAX_SYSID}")
        starts = grid_starts(count, spacing_m)
        specs = tuple(VehicleSpec(i + 1, start_ned_m=p) for i, p in enumerate(starts))
        return _checked(replace(self, vehicles=specs), "<with_vehicles>")


START_MARGIN_M = 0.5  # starts stay this far inside the arena wall
MIN_SPACING_M = 0.6  # rotor discs (0.342 m) clear of each other with a margin


def grid_starts(count: int, spacing_m: float) -> list[tuple[float, float, float]]:
    """`count` floor positions on a square grid, nearest the centre first, inside the arena."""
    limit = ARENA_RADIUS_M - START_MARGIN_M
    spacing = spacing_m
    while spacing >= MIN_SPACING_M:
        k = int(limit // spacing) + 1
        cells = [
            (i * spacing, j * spacing)
            for i in range(-k, k + 1)
            for j in range(-k, k + 1)
            if math.hypot(i * spacing, j * spacing) <= limit
        ]
        if len(cells) >= count:
            cells.sort(key=lambda c: (round(math.hypot(*c), 6), c[0], c[1]))
            return [(n, e, 0.0) for n, e in cells[:count]]
        spacing *= 0.9
    raise ScenarioError(f"vehicles: {count} do not fit in the arena {MIN_SPACING_M} m apart")


def _controller_path(value: Any, source: str, where: str) -> str | None:
    """A vehicle's controller file, relative to the scenario file's folder."""
    if value is None:
        return None
    if not isinstance(value, str) or not value:
        raise ScenarioError(f"{where}: expected a file path, got {value!r}")
    path = Path(value)
    if not path.is_absolute() and not source.startswith("<"):
        path = Path(source).parent / path
    return str(path)


def _float3(value: Any, where: str) -> tuple[float, float, float]:
    if not (isinstance(value, list) and len(value) == 3):
        raise ScenarioError(f"{where}: expected a list of three numbers, got {value!r}")
    out = tuple(_number(v, where) for v in value)
    return (out[0], out[1], out[2])


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _checked(s: Scenario, source: str) -> Scenario:
    def fail(msg: str) -> None:
        raise ScenarioError(f"{source}: {msg}")

    if not 100.0 <= s.physics_hz <= 2000.0:
        fail(f"world.physics_hz {s.physics_hz:g} is not in 100..2000")
    ratio = s.physics_hz / s.frame_hz if s.frame_hz > 0 else 0.0
    if s.frame_hz <= 0 or abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        fail(f"world.frame_hz {s.frame_hz:g} must divide physics_hz {s.physics_hz:g}")
    if (1e6 / s.physics_hz) % 1:
        fail(f"world.physics_hz {s.physics_hz:g} must give a whole number of microseconds")
    if not 0.0 <= s.link_loss < 1.0:
        fail(f"link.loss {s.link_loss:g} is not in [0, 1)")
    if s.link_delay_ms < 0:
        fail(f"link.delay_ms {s.link_delay_ms:g} is negative")
    if s.neighbor_loss is not None and not 0.0 <= s.neighbor_loss < 1.0:
        fail(f"link.neighbor_loss {s.neighbor_loss:g} is not in [0, 1)")
    if s.neighbor_delay_ms is not None and s.neighbor_delay_ms < 0:
        fail(f"link.neighbor_delay_ms {s.neighbor_delay_ms:g} is negative")
    if not 0.0 < s.battery_soc <= 1.0:
        fail(f"sensors.battery_soc {s.battery_soc:g} is not in (0, 1]")
    if not s.vehicles:
        fail("no [[vehicle]]")
    if not (1.0 <= s.arena_radius_m <= 100.0 and 1.0 <= s.arena_height_m <= 100.0):
        fail(f"arena radius_m / height_m must be 1..100 m, got {s.arena_radius_m:g}, "
             f"{s.arena_height_m:g}")  # fmt: skip
    if s.hal_link not in HAL_LINKS:
        fail(f"hal.link {s.hal_link!r} is not one of {HAL_LINKS}")
    if s.mocap_feed not in MOCAP_FEEDS:
        fail(f"mocap.feed {s.mocap_feed!r} is not one of {MOCAP_FEEDS}")
    if s.mocap_feed == "natnet" and not s.mocap_bodies:
        fail("mocap.feed natnet needs mocap.bodies")
    for ev in s.events:
        if ev.kind not in WORLD_EVENT_KINDS:
            fail(f"event kind {ev.kind!r} is not one of {WORLD_EVENT_KINDS}")
        if not 0.0 <= ev.start_s < ev.end_s:
            fail(f"event {ev.kind}: needs 0 <= start_s < end_s")
    seen: set[int] = set()
    for v in s.vehicles:
        if not 1 <= v.sysid <= MAX_SYSID:
            fail(f"vehicle sysid {v.sysid} is not in 1..{MAX_SYSID}")
        if v.sysid in seen:
            fail(f"vehicle sysid {v.sysid} appears twice")
        seen.add(v.sysid)
        n, e, d = v.start_ned_m
        if math.hypot(n, e) > s.arena_radius_m - 0.5 or not -s.arena_height_m < d <= 0.0:
            fail(f"vehicle {v.sysid} start {v.start_ned_m} is outside the arena")
    return s


def parse_scenario(text: str, source: str = "<string>") -> Scenario:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: {exc}") from None
    known = {"name", "world", "sensors", "link", "gcs_link", "vehicle", "event", "flight",
             "criterion", "hal", "mocap", "arena"}  # fmt: skip
    if unknown := set(doc) - known:
        raise ScenarioError(f"{source}: unknown section(s) {sorted(unknown)}")
    world = doc.get("world", {})
    sensors = doc.get("sensors", {})
    link = doc.get("link", {})
    base = Scenario()
    kw: dict[str, Any] = {"name": str(doc.get("name", Path(source).stem))}
    for key in ("physics_hz", "frame_hz", "turbulence"):
        if key in world:
            kw[key] = _number(world[key], f"{source}: world.{key}")
    if "seed" in world:
        if not isinstance(world["seed"], int) or world["seed"] < 0:
            raise ScenarioError(f"{source}: world.seed must be a non-negative integer")
        kw["seed"] = world["seed"]
    if "wind_ned_mps" in world:
        kw["wind_ned_mps"] = _float3(world["wind_ned_mps"], f"{source}: world.wind_ned_mps")
    if "preset" in sensors:
        kw["sensor_preset"] = str(sensors["preset"])
    if "battery_soc" in sensors:
        kw["battery_soc"] = _number(sensors["battery_soc"], f"{source}: sensors.battery_soc")
    if "loss" in link:
        kw["link_loss"] = _number(link["loss"], f"{source}: link.loss")
    if "delay_ms" in link:
        kw["link_delay_ms"] = _number(link["delay_ms"], f"{source}: link.delay_ms")
    for key in ("neighbor_loss", "neighbor_delay_ms"):
        if key in link:
            kw[key] = _number(link[key], f"{source}: link.{key}")
    kw.update(_gcs_link(doc.get("gcs_link", {}), source))
    if "link" in doc.get("hal", {}):
        kw["hal_link"] = str(doc["hal"]["link"])
    arena = doc.get("arena", {})
    if unknown := set(arena) - {"radius_m", "height_m"}:
        raise ScenarioError(f"{source}: arena: unknown key(s) {sorted(unknown)}")
    for key in ("radius_m", "height_m"):
        if key in arena:
            kw[f"arena_{key}"] = _number(arena[key], f"{source}: arena.{key}")
    mocap = doc.get("mocap", {})
    if "feed" in mocap:
        kw["mocap_feed"] = str(mocap["feed"])
    if "bodies" in mocap:
        kw["mocap_bodies"] = str(Path(source).parent / str(mocap["bodies"]))
    vehicles = []
    for i, v in enumerate(doc.get("vehicle", [])):
        where = f"{source}: vehicle[{i}]"
        vehicles.append(
            VehicleSpec(
                sysid=int(v.get("sysid", i + 1)),
                airframe=str(v.get("airframe", "coax")),
                start_ned_m=_float3(v.get("start_ned_m", [0.0, 0.0, 0.0]), f"{where}.start_ned_m"),
                yaw_deg=_number(v.get("yaw_deg", 0.0), f"{where}.yaw_deg"),
                variation_seed=v.get("variation_seed"),
                nominal=bool(v.get("nominal", False)),
                controller=_controller_path(v.get("controller"), source, f"{where}.controller"),
            )
        )
    if vehicles:
        kw["vehicles"] = tuple(vehicles)
    events = []
    for i, ev in enumerate(doc.get("event", [])):
        where = f"{source}: event[{i}]"
        events.append(
            WorldEvent(
                kind=str(ev.get("kind")),
                sysid=int(ev.get("sysid", 1)),
                start_s=_number(ev.get("start_s"), f"{where}.start_s"),
                end_s=_number(ev.get("end_s"), f"{where}.end_s"),
            )
        )
    kw["events"] = tuple(events)
    kw["flight"] = dict(doc.get("flight", {}))
    kw["criteria"] = tuple(doc.get("criterion", []))
    return _checked(replace(base, **kw), source)


_GCS_LINK_KEYS = ("loss", "delay_ms", "jitter_ms")


def _link_faults(table: dict[str, Any], where: str, base: LinkFaults) -> LinkFaults:
    if unknown := set(table) - {*_GCS_LINK_KEYS, "sysid", "vehicle"}:
        raise ScenarioError(f"{where}: unknown key(s) {sorted(unknown)}")
    values = {
        k: _number(table[k], f"{where}.{k}") if k in table else getattr(base, k)
        for k in _GCS_LINK_KEYS
    }
    try:
        return LinkFaults(values["loss"], values["delay_ms"], values["jitter_ms"])
    except ValueError as exc:
        raise ScenarioError(f"{where}: {exc}") from None


def _gcs_link(table: dict[str, Any], source: str) -> dict[str, Any]:
    default = _link_faults(table, f"{source}: gcs_link", LinkFaults())
    overrides = []
    for i, v in enumerate(table.get("vehicle", [])):
        where = f"{source}: gcs_link.vehicle[{i}]"
        if not isinstance(v.get("sysid"), int):
            raise ScenarioError(f"{where}: needs an integer sysid")
        overrides.append((v["sysid"], _link_faults(v, where, default)))
    return {"gcs_link": default, "gcs_link_overrides": tuple(overrides)}


def load_scenario(path: str | Path) -> Scenario:
    """A scenario file by path, or by the name of one shipped in sitl/scenarios/."""
    p = Path(path)
    if not p.exists():
        shipped = resources.files("sitl.scenarios") / f"{p.stem}.toml"
        if not shipped.is_file():
            raise ScenarioError(f"no scenario file {path} (and none shipped named {p.stem!r})")
        return parse_scenario(shipped.read_text(), str(shipped))
    return parse_scenario(p.read_text(), str(p))


def shipped_scenarios() -> list[str]:
    return sorted(
        f.name.removesuffix(".toml")
        for f in resources.files("sitl.scenarios").iterdir()
        if f.name.endswith(".toml")
    )
