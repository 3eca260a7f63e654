"""The Python face of one JSBSim helicopter: actuators in, SI truth out, on integer sim time.

The model runs in-process (jsbsim's FGFDMExec, no telnet, no FlightGear). JSBSim integrates the
rigid body, gravity (WGS-84), the standard atmosphere, the ground contacts and wind/turbulence;
the rotor forces are the aircraft XML's own functions (sitl/aircraft/<model>/README.md).

Arena placement: the arena's NED origin (floor centre) is the geodetic point ARENA_LAT_DEG,
ARENA_LON_DEG on JSBSim's WGS-84 earth, with the floor (JSBSim's terrain) at sea level so that the
atmosphere is ISA sea level (1.225 kg/m^3), the condition the CoaX figures were identified in.
Arena NED is the local tangent plane there; truth maps JSBSim's geodetic position into it to first
order (flightcore.geodesy's tangent scale, every physics step), within a few micrometres of the
exact conversion over the 12 m arena, far below the mocap's error.
"""

from __future__ import annotations

import functools
import math
import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot.hal import ActuatorFrame
from flightcore.geodesy import GeodeticOrigin
from flightcore.rotation import quat_from_euler_floats
from sitl import jsbsim_units as u
from sitl.truth import TruthState
from sitl.variation import AirframeVariation

# JSBSim prints a banner and model-loading chatter to stdout unless told otherwise; a simulator
# world with many vehicles must not. Respect a value the user set.
os.environ.setdefault("JSBSIM_DEBUG", "0")
import jsbsim  # must follow the JSBSIM_DEBUG default

AIRCRAFT_DIR = Path(__file__).resolve().parent / "aircraft"

# ETH Zurich, where the CoaX was identified; any point away from the poles would do.
ARENA_LAT_DEG = 47.3769
ARENA_LON_DEG = 8.5417
ARENA_FLOOR_ALT_M = 0.0

ARENA_ORIGIN = GeodeticOrigin(ARENA_LAT_DEG, ARENA_LON_DEG, ARENA_FLOOR_ALT_M)

_MODEL_NAME = re.compile(r"^[a-z][a-z0-9_]*$")

# Property names of the actuator inputs every UltraSwarm airframe model declares.
_ACTUATOR_PROPS = (
    "fcs/motor-upper-cmd",
    "fcs/motor-lower-cmd",
    "fcs/servo-roll-cmd",
    "fcs/servo-pitch-cmd",
    "fcs/armed",
)


def model_path(model: str) -> Path:
    """The XML file of an airframe model; FileNotFoundError naming the path if it is missing."""
    if not isinstance(model, str) or not _MODEL_NAME.match(model):
        raise ValueError(f"airframe model name {model!r}: expected lower-case letters, digits, _")
    path = AIRCRAFT_DIR / model / f"{model}.xml"
    if not path.is_file():
        known = sorted(p.name for p in AIRCRAFT_DIR.iterdir() if (p / f"{p.name}.xml").is_file())
        raise FileNotFoundError(
            f"no airframe model {model!r}: {path} does not exist (known models: {known})"
        )
    return path


@dataclass(frozen=True, slots=True)
class SkidGeometry:
    """The skid contacts of a model (contacts named skid*), read from its XML.

    Metres in the structural frame (z up), N/m per contact.
    """

    contact_z_m: float  # lowest skid contact
    n_contacts: int
    spring_npm: float  # per contact


def read_skid_geometry(path: Path) -> SkidGeometry:
    """The skid contacts of an aircraft file: where they are and how stiff."""
    root = ET.parse(path).getroot()
    zs: list[float] = []
    springs: list[float] = []
    length_m = {"M": 1.0, "FT": u.M_PER_FT, "IN": u.M_PER_IN}
    for c in root.iter("contact"):
        if not (c.get("name") or "").startswith("skid"):
            continue
        loc = c.find("location")
        spring = c.find("spring_coeff")
        if loc is None or spring is None or spring.text is None:
            raise ValueError(f"{path}: contact {c.get('name')} lacks location or spring_coeff")
        unit = loc.get("unit", "IN")
        z_text = loc.findtext("z")
        if unit not in length_m or z_text is None:
            raise ValueError(f"{path}: contact {c.get('name')}: unsupported location {unit}")
        zs.append(float(z_text) * length_m[unit])
        k_unit = spring.get("unit", "LBS/FT")
        if k_unit == "N/M":
            springs.append(float(spring.text))
        elif k_unit == "LBS/FT":
            springs.append(u.npm_from_lbfpft(float(spring.text)))
        else:
            raise ValueError(f"{path}: contact {c.get('name')}: unsupported spring unit {k_unit}")
    if not zs:
        raise ValueError(f"{path}: no skid contacts (contacts named skid*)")
    if max(springs) - min(springs) > 1e-9 * max(springs):
        raise ValueError(f"{path}: skid contacts must share one spring coefficient")
    return SkidGeometry(min(zs), len(zs), springs[0])


# Layout of Airframe.truth_row(): start index of each field.
TRUTH_ROW_POS = 0
TRUTH_ROW_VEL = 3
TRUTH_ROW_Q = 6
TRUTH_ROW_OMEGA = 10
TRUTH_ROW_ACCEL = 13
TRUTH_ROW_ROTOR = 16
TRUTH_ROW_POWER = 18
TRUTH_ROW_ON_GROUND = 19
TRUTH_ROW_LEN = 20


def truth_from_row(t_us: int, row: np.ndarray) -> TruthState:
    """The TruthState of a truth row (Airframe.truth_row's layout) at t_us; its vectors are
    slices of row (read-only if row is)."""
    return TruthState(
        t_us,
        row[TRUTH_ROW_POS : TRUTH_ROW_POS + 3],
        row[TRUTH_ROW_VEL : TRUTH_ROW_VEL + 3],
        row[TRUTH_ROW_Q : TRUTH_ROW_Q + 4],
        row[TRUTH_ROW_OMEGA : TRUTH_ROW_OMEGA + 3],
        row[TRUTH_ROW_ACCEL : TRUTH_ROW_ACCEL + 3],
        (float(row[TRUTH_ROW_ROTOR]), float(row[TRUTH_ROW_ROTOR + 1])),
        bool(row[TRUTH_ROW_ON_GROUND] > 0.5),
        float(row[TRUTH_ROW_POWER]),
    )


def _vec3(name: str, value: object) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
    return arr


class Airframe:
    """One simulated helicopter stepped by JSBSim at a fixed physics rate.

    model: the name of a directory under sitl/aircraft ("coax", "xcell").
    variation: this airframe's deviations from the nominal model (None: nominal).
    pos_ned_m: where the helicopter starts in arena NED, metres. The z component is the height
        of the skids: z = 0 means resting on the floor (skids touching, springs at their static
        deflection), z = -1 puts the skids 1 m above the floor. truth().pos_ned_m is the CG, so
        at rest its z is -(cg_height_at_rest_m).
    yaw_rad: initial heading (rad, from north towards east); the helicopter starts at rest.
    roll_rad, pitch_rad: initial roll and pitch (rad, ZYX Euler angles), for starts in the air
        (e.g. a trim attitude from hover_trim); must be 0 when starting on the floor.
    physics_hz: the JSBSim step rate; 1e6/physics_hz must be a whole number of microseconds.
    wind_ned_mps, turbulence: see set_wind.
    seed: seeds JSBSim's random generator (turbulence).
    initial_actuators: if given, the rotors start already spun up to these commands (the body
        is held still while they settle; sim time still starts at 0), e.g. for a test that
        starts in hover.
    initial_omega_frd_radps: initial body rates p, q, r (rad/s); zero unless a test needs them.

    Attributes: physics_dt_s and physics_dt_us (the step), t_us (sim time), mass_kg (with the
    variation's payload), cg_height_at_rest_m (CG above the floor resting on the skids).
    Unknown model: FileNotFoundError naming the missing XML path; bad arguments: ValueError or
    TypeError before anything is built.
    """

    def __init__(
        self,
        model: str = "coax",
        *,
        variation: AirframeVariation | None = None,
        pos_ned_m: tuple[float, float, float] | np.ndarray = (0.0, 0.0, 0.0),
        yaw_rad: float = 0.0,
        roll_rad: float = 0.0,
        pitch_rad: float = 0.0,
        physics_hz: float = 400.0,
        wind_ned_mps: tuple[float, float, float] | np.ndarray = (0.0, 0.0, 0.0),
        turbulence: float = 0.0,
        seed: int = 0,
        initial_actuators: ActuatorFrame | None = None,
        initial_omega_frd_radps: tuple[float, float, float] | np.ndarray = (0.0, 0.0, 0.0),
    ) -> None:
        path = model_path(model)
        variation = AirframeVariation() if variation is None else variation
        if not isinstance(variation, AirframeVariation):
            raise TypeError(f"variation must be an AirframeVariation, got {type(variation)}")
        pos = _vec3("pos_ned_m", pos_ned_m)
        omega0 = _vec3("initial_omega_frd_radps", initial_omega_frd_radps)
        if pos[2] > 0.0:
            raise ValueError(f"pos_ned_m z = {pos[2]} m is below the floor (z must be <= 0)")
        for name, angle in (("yaw_rad", yaw_rad), ("roll_rad", roll_rad), ("pitch_rad", pitch_rad)):
            if not isinstance(angle, int | float) or not math.isfinite(angle):
                raise ValueError(f"{name} must be a finite number, got {angle!r}")
        if max(abs(roll_rad), abs(pitch_rad)) > 1.0:
            raise ValueError(f"initial roll/pitch ({roll_rad}, {pitch_rad}) beyond 1 rad")
        if pos[2] == 0.0 and (roll_rad != 0.0 or pitch_rad != 0.0):
            raise ValueError("a helicopter resting on the floor (z = 0) starts level")
        if not isinstance(physics_hz, int | float) or not math.isfinite(physics_hz):
            raise ValueError(f"physics_hz must be a finite number, got {physics_hz!r}")
        if physics_hz <= 0.0:
            raise ValueError(f"physics_hz must be positive, got {physics_hz}")
        dt_us = round(1e6 / physics_hz)
        if dt_us < 1 or abs(dt_us * physics_hz - 1e6) > 1e-6 * physics_hz:
            raise ValueError(
                f"physics_hz={physics_hz}: 1e6/physics_hz = {1e6 / physics_hz} us is not a whole "
                "number of microseconds, so sim time would not be exact"
            )
        if dt_us > 20_000:
            raise ValueError(f"physics_hz={physics_hz} is below 50 Hz, too slow for the rotors")
        if not isinstance(seed, int) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")

        self.model = model
        self.variation = variation
        self.physics_dt_us = dt_us
        self.physics_dt_s = dt_us * 1e-6
        self._steps = 0

        root = jsbsim.get_default_root_dir()
        fdm = jsbsim.FGFDMExec(root)
        fdm.set_aircraft_path(str(AIRCRAFT_DIR))
        fdm.set_engine_path(os.path.join(root, "engine"))
        fdm.set_systems_path(os.path.join(root, "systems"))
        # dt first: JSBSim's filters compute their discrete coefficients from the step size
        # when the model is loaded, so a later set_dt would leave every lag at the wrong speed.
        fdm.set_dt(self.physics_dt_s)
        if not fdm.load_model(model):
            raise RuntimeError(f"JSBSim failed to load {path}")
        self._fdm = fdm
        self._pm = fdm.get_property_manager()
        fdm["simulation/randomseed"] = seed
        fdm["atmosphere/randomseed"] = seed  # the turbulence model's own generator
        self._apply_variation(variation)

        # First IC pass: JSBSim computes the mass properties (with the payload) we need for the
        # resting height. Then place the helicopter and initialise again.
        fdm["ic/terrain-elevation-ft"] = u.ft_from_m(ARENA_FLOOR_ALT_M)
        fdm["ic/h-agl-ft"] = u.ft_from_m(10.0)
        if not fdm.run_ic():
            raise RuntimeError(f"JSBSim run_ic failed for {path}")
        skids = read_skid_geometry(path)
        weight_n = u.n_from_lbf(fdm["inertia/weight-lbs"])
        cg_z_m = u.m_from_in(fdm["inertia/cg-z-in"])
        static_deflection_m = weight_n / (skids.n_contacts * skids.spring_npm)
        self.cg_height_at_rest_m = cg_z_m - skids.contact_z_m - static_deflection_m
        self.mass_kg = u.kg_from_slug(fdm["inertia/mass-slugs"])

        self._r_north_m, self._r_east_m = ARENA_ORIGIN.tangent_scale_m()  # m per rad
        self._lat0_rad = math.radians(ARENA_LAT_DEG)
        self._lon0_rad = math.radians(ARENA_LON_DEG)
        cg_height_m = self.cg_height_at_rest_m - pos[2]
        fdm["ic/lat-geod-rad"] = self._lat0_rad + pos[0] / self._r_north_m
        fdm["ic/long-gc-rad"] = self._lon0_rad + pos[1] / self._r_east_m
        fdm["ic/h-agl-ft"] = u.ft_from_m(cg_height_m)
        fdm["ic/psi-true-rad"] = yaw_rad
        fdm["ic/phi-rad"] = roll_rad
        fdm["ic/theta-rad"] = pitch_rad
        for name in ("ic/u-fps", "ic/v-fps", "ic/w-fps"):
            fdm[name] = 0.0
        fdm["ic/p-rad_sec"], fdm["ic/q-rad_sec"], fdm["ic/r-rad_sec"] = omega0
        if not fdm.run_ic():
            raise RuntimeError(f"JSBSim run_ic failed for {path}")

        def node(name: str) -> jsbsim.FGPropertyNode:
            n = self._pm.get_node(name)
            if n is None:
                raise RuntimeError(f"model {model} ({path}) has no property {name}")
            return n

        self._in = tuple(node(p) for p in _ACTUATOR_PROPS)
        self._truth_nodes = tuple(
            node(p)
            for p in (
                "position/lat-geod-rad",
                "position/long-gc-rad",
                "position/geod-alt-ft",
                "velocities/v-north-fps",
                "velocities/v-east-fps",
                "velocities/v-down-fps",
                "attitude/phi-rad",
                "attitude/theta-rad",
                "attitude/psi-rad",
                "velocities/p-rad_sec",
                "velocities/q-rad_sec",
                "velocities/r-rad_sec",
                "forces/fbx-total-lbs",
                "forces/fby-total-lbs",
                "forces/fbz-total-lbs",
                "inertia/mass-slugs",
                "fcs/rotor/upper-omega-radps",
                "fcs/rotor/lower-omega-radps",
                "fcs/rotor/power-W",
            )
        )
        # truth_row()'s position and attitude properties, for pose_row().
        self._pose_nodes = self._truth_nodes[0:3] + self._truth_nodes[6:9]
        n_gear = int(fdm["gear/num-units"])
        wow = []
        for i in range(n_gear):
            name = f"gear/unit[{i}]/WOW"
            wow.append(node(name if self._pm.hasNode(name) else f"contact/unit[{i}]/WOW"))
        self._wow_nodes = tuple(wow)
        self._hold_node = node("forces/hold-down")
        self._truth_cache: TruthState | None = None
        self._row: np.ndarray | None = None
        self._row_t_us = -1
        self.set_actuators(ActuatorFrame(0))
        if initial_actuators is not None:
            self._spin_up(initial_actuators)
        # After the last run_ic: JSBSim's initial conditions carry their own (zero) wind.
        self.set_wind(wind_ned_mps, turbulence)

    # -- configuration -------------------------------------------------------------------------

    def _apply_variation(self, v: AirframeVariation) -> None:
        fdm = self._fdm
        for prop, value in (
            ("fcs/var/motor-scale-upper", v.motor_scale_upper),
            ("fcs/var/motor-scale-lower", v.motor_scale_lower),
            ("fcs/var/thrust-scale-upper", v.thrust_scale_upper),
            ("fcs/var/thrust-scale-lower", v.thrust_scale_lower),
            ("fcs/var/torque-scale-upper", v.torque_scale_upper),
            ("fcs/var/torque-scale-lower", v.torque_scale_lower),
            ("fcs/var/servo-roll-offset", v.servo_roll_offset),
            ("fcs/var/servo-pitch-offset", v.servo_pitch_offset),
        ):
            if not self._pm.hasNode(prop):
                raise RuntimeError(f"model {self.model} does not declare {prop}")
            fdm[prop] = value
        nominal_mass_kg = u.kg_from_lb(fdm["inertia/empty-weight-lbs"])
        if v.payload_kg <= -0.5 * nominal_mass_kg:
            raise ValueError(f"payload_kg={v.payload_kg} leaves less than half the airframe")
        # The payload point mass sits at the nominal CG plus the offset; structural axes are
        # X aft, Y right, Z up, in inches.
        cg = [fdm[f"inertia/cg-{a}-in"] for a in "xyz"]
        off = v.cg_offset_frd_m
        fdm["inertia/pointmass-weight-lbs[0]"] = u.lb_from_kg(v.payload_kg)
        fdm["inertia/pointmass-location-X-inches[0]"] = cg[0] - u.in_from_m(off[0])
        fdm["inertia/pointmass-location-Y-inches[0]"] = cg[1] + u.in_from_m(off[1])
        fdm["inertia/pointmass-location-Z-inches[0]"] = cg[2] - u.in_from_m(off[2])

    def set_wind(
        self, wind_ned_mps: tuple[float, float, float] | np.ndarray, turbulence: float = 0.0
    ) -> None:
        """Steady wind (m/s, NED, the direction the air moves to) and turbulence.

        turbulence: the MIL-F-8785C low-altitude intensity parameter, the wind speed at 20 ft
            (m/s) of JSBSim's Tustin-form Dryden model: sigma_w = 0.1 * turbulence, the
            horizontal sigmas about 2.7 times that near the floor. 0 turns turbulence off.
            JSBSim's Dryden model is a frozen field the vehicle flies through: its time scales
            are L/airspeed (L = 3 m vertical, about 23 m horizontal near the floor), so it is
            exactly off at zero airspeed and slow in a still-air hover; it acts fully with a
            wind or in forward flight.
        """
        wind = _vec3("wind_ned_mps", wind_ned_mps)
        if not isinstance(turbulence, int | float) or not math.isfinite(turbulence):
            raise ValueError(f"turbulence must be a finite number, got {turbulence!r}")
        if turbulence < 0.0:
            raise ValueError(f"turbulence must be >= 0, got {turbulence}")
        fdm = self._fdm
        fdm["atmosphere/wind-north-fps"] = u.ft_from_m(wind[0])
        fdm["atmosphere/wind-east-fps"] = u.ft_from_m(wind[1])
        fdm["atmosphere/wind-down-fps"] = u.ft_from_m(wind[2])
        fdm["atmosphere/turb-type"] = 4 if turbulence > 0.0 else 0  # 4: ttTustin, 0: none
        fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = u.ft_from_m(turbulence)
        # Any non-zero exceedance index switches the model on; below 1000 ft only W20 sets the
        # intensities, so which index does not matter in the arena.
        fdm["atmosphere/turbulence/milspec/severity"] = 3 if turbulence > 0.0 else 0

    # -- stepping --------------------------------------------------------------------------------

    @property
    def t_us(self) -> int:
        """Sim time in integer microseconds since the start (0 after construction)."""
        return self._steps * self.physics_dt_us

    def set_actuators(self, act: ActuatorFrame) -> None:
        """Hold these commands from the next step on (clipped to range; NaN means off/centred).

        armed False stops the motors whatever the motor commands say; the servos still move.
        """
        if not isinstance(act, ActuatorFrame):
            raise TypeError(f"set_actuators takes an ActuatorFrame, got {type(act)}")
        # Frames already in range (the usual case) are used as they are: clipped() would make
        # the same frame anew. NaN fails these comparisons, so it is clipped (to 0) as before.
        in_range = (
            0.0 <= act.motor_upper <= 1.0
            and 0.0 <= act.motor_lower <= 1.0
            and -1.0 <= act.servo_roll <= 1.0
            and -1.0 <= act.servo_pitch <= 1.0
        )
        c = act if in_range else act.clipped()
        armed = bool(c.armed)
        mu, ml, sr, sp, arm = self._in
        mu.set_double_value(c.motor_upper if armed else 0.0)
        ml.set_double_value(c.motor_lower if armed else 0.0)
        sr.set_double_value(c.servo_roll)
        sp.set_double_value(c.servo_pitch)
        arm.set_double_value(1.0 if armed else 0.0)

    def step(self, n_steps: int = 1) -> None:
        """Advance the physics n_steps * physics_dt_s."""
        if not isinstance(n_steps, int) or n_steps < 0:
            raise ValueError(f"n_steps must be a non-negative integer, got {n_steps!r}")
        run = self._fdm.run
        for _ in range(n_steps):
            if not run():
                raise RuntimeError(f"JSBSim stopped at t_us={self.t_us}")
            self._steps += 1

    def hold_body(self, held: bool) -> None:
        """Freeze (True) or free the rigid body's accelerations: JSBSim's hold-down.

        While held, the forces and moments are still computed and the rotors, servos and flybar
        still evolve, but velocities and rates stay what they were. For trim and for measuring
        the model's parts (tests); a flying vehicle is never held. Sim time advances as usual.
        """
        self._hold_node.set_double_value(1.0 if held else 0.0)

    def _spin_up(self, act: ActuatorFrame, settle_s: float = 3.0) -> None:
        """Bring the rotor states to `act` while the body is held (not part of sim time)."""
        self.set_actuators(act)
        self.hold_body(True)
        run = self._fdm.run
        for _ in range(round(settle_s / self.physics_dt_s)):
            run()
        self.hold_body(False)
        self._truth_cache = None
        self._row = None
        # Re-apply the initial conditions (the hold kept position but zeroed any initial rates);
        # run_ic keeps the flight-control states, so the rotors stay spun up.
        if not self._fdm.run_ic():
            raise RuntimeError(f"JSBSim run_ic failed for {self.model}")
        self.set_actuators(act)

    # -- output ----------------------------------------------------------------------------------

    def truth_row(self) -> np.ndarray:
        """The helicopter now as one read-only float array, shape (TRUTH_ROW_LEN,), laid out as
        TRUTH_ROW_* say: pos_ned_m (3), vel_ned_mps (3), q_ned_frd [w, x, y, z] (4),
        omega_frd_radps (3), accel_frd_mps2 (3), rotor_speed_radps upper, lower (2), power_w,
        on_ground (1.0 or 0.0). SI units, arena frames, the same values truth() gives.

        One pass over pre-bound property nodes per physics step (cached until the next step),
        so a world can stack N vehicles' rows into one (N, TRUTH_ROW_LEN) array cheaply.
        """
        if self._row_t_us == self.t_us and self._row is not None:
            return self._row
        row = np.array(self.truth_values())
        row.flags.writeable = False
        self._row, self._row_t_us = row, self.t_us
        return row

    def truth_values(self) -> tuple[float, ...]:
        """truth_row() as a tuple of TRUTH_ROW_LEN floats, read afresh (not cached), for a
        world that stacks N vehicles into one array with a single numpy call."""
        (lat, lon, alt_ft, vn, ve, vd, phi, theta, psi, p, q, r, fx, fy, fz, m_slug, wu, wl, pw) = [
            n.get_double_value() for n in self._truth_nodes
        ]
        ft = u.M_PER_FT
        acc = ft / m_slug  # specific force = non-gravitational force / mass, JSBSim units
        return (
            (lat - self._lat0_rad) * self._r_north_m,
            (lon - self._lon0_rad) * self._r_east_m,
            ARENA_FLOOR_ALT_M - alt_ft * ft,
            vn * ft,
            ve * ft,
            vd * ft,
            *quat_from_euler_floats(phi, theta, psi),  # q_ned_frd [w, x, y, z]
            p,
            q,
            r,
            fx * acc,
            fy * acc,
            fz * acc,
            wu,
            wl,
            pw,
            1.0 if any(n.get_double_value() > 0.5 for n in self._wow_nodes) else 0.0,
        )

    def pose_row(self) -> tuple[float, ...]:
        """Position and attitude now, 7 floats: pos_ned_m (3), q_ned_frd [w, x, y, z] (4) —
        truth_row()'s first and third fields, the same values, read from JSBSim's six pose
        properties only (what motion capture sees, between HAL frames). Not cached."""
        if self._row_t_us == self.t_us and self._row is not None:
            return tuple(self._row[0:3].tolist() + self._row[6:10].tolist())
        lat, lon, alt_ft = (n.get_double_value() for n in self._pose_nodes[:3])
        phi, theta, psi = (n.get_double_value() for n in self._pose_nodes[3:])
        return (
            (lat - self._lat0_rad) * self._r_north_m,
            (lon - self._lon0_rad) * self._r_east_m,
            ARENA_FLOOR_ALT_M - alt_ft * u.M_PER_FT,
            *quat_from_euler_floats(phi, theta, psi),
        )

    def truth(self) -> TruthState:
        """The helicopter now, in SI units and arena frames (see sitl.truth.TruthState).

        Cheap by design (it is read every sensor frame): the vectors are read-only slices of
        truth_row(); repeated calls between steps return the same object.
        """
        if self._truth_cache is not None and self._truth_cache.t_us == self.t_us:
            return self._truth_cache
        self._truth_cache = truth_from_row(self.t_us, self.truth_row())
        return self._truth_cache

    def property(self, name: str) -> float:
        """A raw JSBSim property (JSBSim units), for tests and diagnostics only."""
        if not self._pm.hasNode(name):
            raise KeyError(f"model {self.model} has no property {name}")
        return float(self._fdm[name])


def hover_trim(model: str = "coax", variation: AirframeVariation | None = None) -> dict:
    """Actuator commands and attitude of a still hover of a model with a variation, found on it.

    The helicopter is held still in the air (JSBSim's hold-down: forces are computed, the body
    does not move) at a trial attitude, and Newton's method on the four actuator commands and
    the roll and pitch angles drives the model's own rotor, hub and tail forces and moments to
    balance the weight: zero net force in all three body axes and zero moments about the CG.
    Every evaluation lets the rotor, swashplate and flybar states settle first. A nominal coax
    trims level; a single-rotor helicopter hangs a little rolled against its tail rotor's push,
    and a CG offset tilts any airframe.

    Returns a dict: motor_upper, motor_lower (0..1), servo_roll, servo_pitch (-1..1), roll_rad,
    pitch_rad (the trim attitude), omega_upper_radps, omega_lower_radps (the settled rotor
    speeds), power_w, weight_n, residual_n (the largest remaining force or moment error, N or
    N*m) and iterations; a fresh dict each call. The solution is a pure function of the model
    file and the variation, so it is computed once per (model, variation) and process.
    """
    variation = AirframeVariation() if variation is None else variation
    return dict(_solve_hover_trim(model, variation))


@functools.lru_cache(maxsize=256)
def _solve_hover_trim(model: str, variation: AirframeVariation) -> tuple[tuple[str, float], ...]:
    """The solver behind hover_trim, as an immutable (cacheable) tuple of items."""
    af = Airframe(model, variation=variation, pos_ned_m=(0.0, 0.0, -3.0))
    fdm = af._fdm
    # The weight the rotors must carry is the mass times the gravity the model feels at the
    # arena: JSBSim's WGS-84 gravitation less the earth rotation's centrifugal part (about
    # 9.808 m/s^2 here, not standard gravity). One free step from rest, rotors off, measures it.
    fdm.run()
    weight_n = af.mass_kg * u.m_from_ft(fdm["accelerations/wdot-ft_sec2"])
    settle_steps = round(2.0 / af.physics_dt_s)

    def residual(x: np.ndarray) -> np.ndarray:
        roll, pitch = x[4], x[5]
        fdm["ic/phi-rad"] = roll
        fdm["ic/theta-rad"] = pitch
        if not fdm.run_ic():  # keeps the rotor, swashplate and flybar states
            raise RuntimeError(f"JSBSim run_ic failed for {model}")
        af.hold_body(True)
        af.set_actuators(ActuatorFrame(0, x[0], x[1], x[2], x[3], armed=True))
        for _ in range(settle_steps):
            fdm.run()
        gravity_frd = weight_n * np.array(
            [-math.sin(pitch), math.sin(roll) * math.cos(pitch), math.cos(roll) * math.cos(pitch)]
        )
        force_frd = np.array([u.n_from_lbf(fdm[f"forces/fb{a}-external-lbs"]) for a in "xyz"])
        moment_frd = np.array([u.nm_from_lbfft(fdm[f"moments/{a}-external-lbsft"]) for a in "lmn"])
        return np.concatenate([force_frd + gravity_frd, moment_frd])

    x = np.array([0.6, 0.6, 0.0, 0.0, 0.0, 0.0])
    step = np.full(6, 1e-4)
    iterations = 0
    res = residual(x)
    for iterations in range(1, 16):  # noqa: B007  (reported below)
        jac = np.empty((6, 6))
        for j in range(6):
            xp = x.copy()
            xp[j] += step[j]
            jac[:, j] = (residual(xp) - res) / step[j]
        x = x - np.linalg.solve(jac, res)
        in_range = 0.0 < x[0] < 1.0 and 0.0 < x[1] < 1.0 and np.all(np.abs(x[2:4]) < 1.0)
        if not in_range or np.any(np.abs(x[4:]) > 0.5):
            raise RuntimeError(f"{model}: no hover trim within the actuator ranges ({x})")
        res = residual(x)
        if np.max(np.abs(res)) < 1e-7:
            break
    else:
        raise RuntimeError(f"{model}: hover trim did not converge (residual {res})")
    result = {
        "motor_upper": float(x[0]),
        "motor_lower": float(x[1]),
        "servo_roll": float(x[2]),
        "servo_pitch": float(x[3]),
        "roll_rad": float(x[4]),
        "pitch_rad": float(x[5]),
        "omega_upper_radps": af.property("fcs/rotor/upper-omega-radps"),
        "omega_lower_radps": af.property("fcs/rotor/lower-omega-radps"),
        "power_w": af.property("fcs/rotor/power-W"),
        "weight_n": float(weight_n),
        "residual_n": float(np.max(np.abs(res))),
        "iterations": iterations,
    }
    return tuple(result.items())
