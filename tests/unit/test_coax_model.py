"""The CoaX JSBSim model against the published figures and against physics, on sim time.

Reference figures: docs/reference.md (Fankhauser et al., IROS 2011). Every check here
would fail if a sign, a time constant, a unit conversion or a moment arm in coax.xml were wrong.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.hal import ActuatorFrame
from flightcore.constants import ISA_SEA_LEVEL_DENSITY_KGPM3
from flightcore.rotation import quat_to_euler
from sitl.airframe import Airframe, hover_trim, model_path
from sitl.variation import AirframeVariation

pytestmark = pytest.mark.unit

RPM = 2.0 * math.pi / 60.0
REF_HOVER_UPPER_RADPS = 2020 * RPM
REF_HOVER_LOWER_RADPS = 2200 * RPM
MASS_KG = 0.302
KT_UPPER, KT_LOWER = 2.26e-5, 3.15e-5
KM_UPPER, KM_LOWER = 9.97e-7, 8.97e-7
TAU_UPPER_S, TAU_LOWER_S = 0.185, 0.115
TAU_BAR_S = 1.6
TAU_SWASH_S = 0.08
MAX_TILT_RAD = math.radians(15.0)
HUB_LOWER_M = 0.103
CD_AREA_M2 = 1.05 * 0.02


@pytest.fixture(scope="module")
def trim() -> dict:
    return hover_trim("coax")


def hover_frame(trim: dict, **changes: float) -> ActuatorFrame:
    values = {
        "motor_upper": trim["motor_upper"],
        "motor_lower": trim["motor_lower"],
        "servo_roll": trim["servo_roll"],
        "servo_pitch": trim["servo_pitch"],
    }
    values.update(changes)
    return ActuatorFrame(0, armed=True, **values)


def hovering(trim: dict, **kwargs) -> Airframe:
    """A nominal CoaX 2 m up with its rotors at hover speed, at rest, t_us = 0."""
    kwargs.setdefault("pos_ned_m", (0.0, 0.0, -2.0))
    af = Airframe(
        "coax",
        initial_actuators=hover_frame(trim),
        roll_rad=trim["roll_rad"],
        pitch_rad=trim["pitch_rad"],
        **kwargs,
    )
    af.set_actuators(hover_frame(trim))
    return af


def time_to_fraction(t_s: np.ndarray, y: np.ndarray, y0: float, y1: float, frac: float) -> float:
    """First time (linear interpolation) at which y has gone `frac` of the way from y0 to y1."""
    progress = (y - y0) / (y1 - y0)
    i = int(np.argmax(progress >= frac))
    assert progress[i] >= frac, "the response never got there"
    return float(np.interp(frac, progress[i - 1 : i + 1], t_s[i - 1 : i + 1]))


def test_hover_trim_matches_reference_rotor_speeds_and_power(trim: dict) -> None:
    assert trim["residual_n"] < 1e-6
    assert trim["omega_upper_radps"] == pytest.approx(REF_HOVER_UPPER_RADPS, rel=0.10)
    assert trim["omega_lower_radps"] == pytest.approx(REF_HOVER_LOWER_RADPS, rel=0.10)
    # Zero net yaw moment and weight carried, from the published k_T, k_M (independent of the
    # model's own solution): k_Mu Wu^2 = k_Ml Wl^2 and k_Tu Wu^2 + k_Tl Wl^2 = m g.
    ratio_sq = KM_UPPER / KM_LOWER
    wu_sq = trim["weight_n"] / (KT_UPPER + KT_LOWER * ratio_sq)
    assert trim["omega_upper_radps"] == pytest.approx(math.sqrt(wu_sq), rel=1e-4)
    assert trim["omega_lower_radps"] == pytest.approx(math.sqrt(wu_sq * ratio_sq), rel=1e-4)
    assert trim["weight_n"] == pytest.approx(MASS_KG * 9.81, rel=0.003)
    assert trim["power_w"] == pytest.approx(36.0, rel=0.10)
    assert abs(trim["servo_roll"]) < 1e-6 and abs(trim["servo_pitch"]) < 1e-6
    assert abs(trim["roll_rad"]) < 1e-6 and abs(trim["pitch_rad"]) < 1e-6  # nominal: level
    assert 0.6 < trim["motor_upper"] < 0.8 and 0.6 < trim["motor_lower"] < 0.8


def test_trimmed_hover_holds_still_with_no_yaw(trim: dict) -> None:
    af = hovering(trim)
    start = af.truth()
    af.step(round(5.0 / af.physics_dt_s))
    end = af.truth()
    assert end.t_us == 5_000_000
    assert abs(end.omega_frd_radps[2]) < 1e-3
    assert np.max(np.abs(end.omega_frd_radps)) < 1e-3
    assert np.linalg.norm(end.pos_ned_m - start.pos_ned_m) < 0.01
    assert np.linalg.norm(end.vel_ned_mps) < 0.005
    assert end.rotor_speed_radps == pytest.approx(
        (trim["omega_upper_radps"], trim["omega_lower_radps"]), rel=1e-6
    )
    assert not end.on_ground
    # Hovering, the accelerometer reads about -g along body z.
    assert end.accel_frd_mps2 == pytest.approx([0.0, 0.0, -9.81], abs=0.01)


@pytest.mark.parametrize("delta", [+0.02, -0.02])
def test_differential_rotor_speed_yaws_the_documented_way(trim: dict, delta: float) -> None:
    """Raising the lower (counter-clockwise) rotor yaws the nose right, to the rate where the
    air-relative rotor speeds balance the drag torques again."""
    af = hovering(trim)
    af.set_actuators(hover_frame(trim, motor_lower=trim["motor_lower"] + delta))
    af.step(round(0.3 / af.physics_dt_s))
    assert np.sign(af.truth().omega_frd_radps[2]) == np.sign(delta)
    af.step(round(2.7 / af.physics_dt_s))
    t = af.truth()
    wu, wl = t.rotor_speed_radps
    # Steady state: k_Ml (Wl - r)^2 = k_Mu (Wu + r)^2.
    r_expected = (math.sqrt(KM_LOWER) * wl - math.sqrt(KM_UPPER) * wu) / (
        math.sqrt(KM_LOWER) + math.sqrt(KM_UPPER)
    )
    assert np.sign(r_expected) == np.sign(delta)
    assert t.omega_frd_radps[2] == pytest.approx(r_expected, rel=0.03)


@pytest.mark.parametrize(
    ("servo", "axis"), [("servo_roll", 0), ("servo_pitch", 1)], ids=["roll", "pitch"]
)
@pytest.mark.parametrize("sign", [+1.0, -1.0])
def test_cyclic_step_tilts_the_right_way(trim: dict, servo: str, axis: int, sign: float) -> None:
    """Positive servo_roll rolls right and drifts right; positive servo_pitch pitches nose up
    and drifts backwards. The flybar then brings the attitude back: the CoaX's cyclic commands
    a velocity rather than an attitude (the lower rotor's tilted thrust balances rotor drag)."""
    af = hovering(trim)
    af.set_actuators(hover_frame(trim, **{servo: trim[servo] + 0.3 * sign}))
    af.step(round(0.15 / af.physics_dt_s))
    t = af.truth()
    assert np.sign(t.omega_frd_radps[axis]) == sign
    assert abs(t.omega_frd_radps[1 - axis]) < 0.2 * abs(t.omega_frd_radps[axis])
    af.step(round(0.1 / af.physics_dt_s))
    tilt = quat_to_euler(af.truth().q_ned_frd)[axis]
    assert np.sign(tilt) == sign and abs(tilt) > math.radians(1.5)
    af.step(round(2.75 / af.physics_dt_s))
    t = af.truth()
    roll, pitch, _ = quat_to_euler(t.q_ned_frd)
    assert max(abs(roll), abs(pitch)) < math.radians(2.0)  # settled near level
    # heading north: body +y is east, body +x is north
    drift = t.vel_ned_mps[1] if axis == 0 else -t.vel_ned_mps[0]
    assert drift > 0.1 if sign > 0 else drift < -0.1
    across = t.vel_ned_mps[0] if axis == 0 else t.vel_ned_mps[1]
    assert abs(across) < 0.3 * abs(drift)


@pytest.mark.parametrize("servo", ["servo_roll", "servo_pitch"])
def test_cyclic_moment_follows_with_the_swashplate_lag(trim: dict, servo: str) -> None:
    """Body held: the rolling (pitching) moment about the CG after a servo step rises as a
    first-order lag of 0.08 s to h_lower * T_lower * sin(fraction * 15 deg)."""
    af = hovering(trim)
    af.hold_body(True)
    moment = "moments/l-external-lbsft" if servo == "servo_roll" else "moments/m-external-lbsft"
    m0 = af.property(moment)
    af.set_actuators(hover_frame(trim, **{servo: 0.4}))
    n = round(0.6 / af.physics_dt_s)
    t_s = np.arange(1, n + 1) * af.physics_dt_s
    m = np.empty(n)
    for i in range(n):
        af.step()
        m[i] = af.property(moment)
    tau = time_to_fraction(t_s, m, m0, m[-1], 1.0 - math.exp(-1.0))
    assert tau == pytest.approx(TAU_SWASH_S, rel=0.10)
    thrust_lower_n = KT_LOWER * trim["omega_lower_radps"] ** 2
    expected_nm = HUB_LOWER_M * thrust_lower_n * math.sin(0.4 * MAX_TILT_RAD)
    assert (m[-1] - m0) * 1.3558179483 == pytest.approx(expected_nm, rel=0.03)


@pytest.mark.parametrize("rotor", [0, 1], ids=["upper", "lower"])
def test_rotor_speed_time_constants(trim: dict, rotor: int) -> None:
    af = hovering(trim)
    af.hold_body(True)
    w0 = af.truth().rotor_speed_radps[rotor]
    key = ("motor_upper", "motor_lower")[rotor]
    af.set_actuators(hover_frame(trim, **{key: trim[key] + 0.1}))
    n = round(1.5 / af.physics_dt_s)
    t_s = np.arange(1, n + 1) * af.physics_dt_s
    w = np.empty(n)
    for i in range(n):
        af.step()
        w[i] = af.truth().rotor_speed_radps[rotor]
    w_final = (trim[key] + 0.1) * 320.0
    assert w[-1] == pytest.approx(w_final, rel=1e-3)
    tau = time_to_fraction(t_s, w, w0, w_final, 1.0 - math.exp(-1.0))
    assert tau == pytest.approx((TAU_UPPER_S, TAU_LOWER_S)[rotor], rel=0.10)


@pytest.mark.parametrize("axis", [0, 1], ids=["roll", "pitch"])
def test_flybar_follows_the_shaft_with_its_time_constant(axis: int) -> None:
    """Rotors off, falling freely high above the floor while turning at a constant rate (no
    moments act): the bar's tilt relative to the body settles to -tau_bar * rate with time
    constant tau_bar, as d(beta)/dt = -rate - beta/tau_bar says."""
    rate = np.zeros(3)
    rate[axis] = 0.05
    af = Airframe("coax", pos_ned_m=(0.0, 0.0, -300.0), initial_omega_frd_radps=rate)
    prop = ("fcs/flybar/beta-roll-rad", "fcs/flybar/beta-pitch-rad")[axis]
    dt_s = af.physics_dt_s
    n = round(8.0 / dt_s)
    beta = np.empty(n)
    for i in range(n):
        af.step()
        beta[i] = af.property(prop)
    t_s = np.arange(1, n + 1) * dt_s
    # Constant up to the earth's rate (7.3e-5 rad/s): JSBSim's body rates are relative to the
    # rotating earth, whose rate vector turns in body axes as the body rolls.
    assert af.truth().omega_frd_radps[axis] == pytest.approx(0.05, abs=2e-4)
    beta_final = -TAU_BAR_S * 0.05
    assert beta[-1] == pytest.approx(beta_final * (1.0 - math.exp(-8.0 / TAU_BAR_S)), rel=0.01)
    tau = time_to_fraction(t_s, beta, 0.0, beta_final, 1.0 - math.exp(-1.0))
    assert tau == pytest.approx(TAU_BAR_S, rel=0.10)


def test_flybar_gives_the_upper_rotor_a_restoring_moment(trim: dict) -> None:
    """Hovering, set rolling right (p > 0): the bar tilts the upper thrust left, a negative
    rolling moment h_upper * T_upper * sin(beta) about the CG that stops the roll."""
    af = Airframe(
        "coax",
        pos_ned_m=(0.0, 0.0, -2.0),
        initial_actuators=hover_frame(trim),
        initial_omega_frd_radps=(0.5, 0.0, 0.0),
    )
    assert af.truth().omega_frd_radps[0] == pytest.approx(0.5)
    af.step(round(0.1 / af.physics_dt_s))
    beta = af.property("fcs/flybar/beta-roll-rad")
    assert -0.06 < beta < -0.02  # about -0.5 rad/s * 0.1 s, less the relaxation
    upper_fy_n = af.property("fcs/rotor/upper-fy-N")
    thrust_upper_n = af.property("fcs/rotor/upper-thrust-N")
    assert upper_fy_n == pytest.approx(thrust_upper_n * math.sin(beta), rel=1e-6)
    assert af.property("moments/l-external-lbsft") < 0.0
    af.step(round(0.4 / af.physics_dt_s))
    t = af.truth()
    assert abs(t.omega_frd_radps[0]) < 0.25  # the roll has been stopped and turned back
    assert abs(quat_to_euler(t.q_ned_frd)[0]) < math.radians(5.0)


def test_resting_on_the_ground_does_not_drift_or_bounce() -> None:
    af = Airframe("coax", pos_ned_m=(1.0, -2.0, 0.0), yaw_rad=0.7)
    start = af.truth()
    assert start.on_ground
    assert start.pos_ned_m == pytest.approx([1.0, -2.0, -af.cg_height_at_rest_m], abs=1e-6)
    zs = []
    for _ in range(100):
        af.step(40)  # 0.1 s
        t = af.truth()
        zs.append(t.pos_ned_m[2])
        assert t.on_ground
    end = af.truth()
    assert end.t_us == 10_000_000
    assert np.linalg.norm(end.pos_ned_m[:2] - start.pos_ned_m[:2]) < 1e-4
    assert max(zs) - min(zs) < 2e-4  # no bounce: sub-0.2 mm vertical motion
    assert abs(end.pos_ned_m[2] - start.pos_ned_m[2]) < 2e-4
    assert np.linalg.norm(end.vel_ned_mps) < 1e-4
    assert np.linalg.norm(end.omega_frd_radps) < 1e-4
    # At rest the accelerometer reads the reaction to gravity: about -g along body z.
    assert end.accel_frd_mps2 == pytest.approx([0.0, 0.0, -9.808], abs=0.005)
    assert quat_to_euler(end.q_ned_frd)[2] == pytest.approx(0.7, abs=1e-5)


def test_five_percent_rotor_speed_step_climbs_as_physics_says(trim: dict) -> None:
    """Both rotors' commands +5 % from hover: thrust rises by 1.05^2 with the motor lags; an
    independent integration of m dw/dt = -(T(t) - W) - drag (fuselage Cd*A, 1/2 rho w|w|)
    predicts the climb in 3 s."""
    af = hovering(trim)
    z0 = af.truth().pos_ned_m[2]
    af.set_actuators(
        hover_frame(
            trim, motor_upper=trim["motor_upper"] * 1.05, motor_lower=trim["motor_lower"] * 1.05
        )
    )
    af.step(round(3.0 / af.physics_dt_s))
    climb_m = z0 - af.truth().pos_ned_m[2]

    dt = 1e-4
    w_n = trim["weight_n"]
    mass = w_n / 9.8084
    wu0, wl0 = trim["omega_upper_radps"], trim["omega_lower_radps"]
    h = v = 0.0
    for i in range(round(3.0 / dt)):
        t = (i + 0.5) * dt
        wu = wu0 * (1.0 + 0.05 * (1.0 - math.exp(-t / TAU_UPPER_S)))
        wl = wl0 * (1.0 + 0.05 * (1.0 - math.exp(-t / TAU_LOWER_S)))
        thrust = KT_UPPER * wu**2 + KT_LOWER * wl**2
        drag = 0.5 * ISA_SEA_LEVEL_DENSITY_KGPM3 * CD_AREA_M2 * v * abs(v)
        v += (thrust - w_n - drag) / mass * dt
        h += v * dt
    assert 3.0 < h < 4.5
    assert climb_m == pytest.approx(h, rel=0.03)


def test_sim_time_is_exact_integer_microseconds() -> None:
    af = Airframe("coax", physics_hz=500)
    assert af.physics_dt_s == 0.002
    af.step(1234)
    assert af.t_us == 1234 * 2000
    assert af.truth().t_us == af.t_us


def test_disarmed_motors_stay_stopped() -> None:
    af = Airframe("coax")
    af.set_actuators(ActuatorFrame(0, 1.0, 1.0, 0.0, 0.0, armed=False))
    af.step(400)
    t = af.truth()
    assert t.rotor_speed_radps == (0.0, 0.0)
    assert t.power_w == 0.0
    assert t.on_ground


def test_bad_input_is_refused_and_changes_nothing() -> None:
    with pytest.raises(FileNotFoundError, match=r"aircraft/nosuch/nosuch\.xml"):
        Airframe("nosuch")
    with pytest.raises(FileNotFoundError, match="nosuch"):
        model_path("nosuch")
    with pytest.raises(ValueError, match="microseconds"):
        Airframe("coax", physics_hz=300)
    with pytest.raises(ValueError, match="below the floor"):
        Airframe("coax", pos_ned_m=(0.0, 0.0, 0.5))
    with pytest.raises(ValueError, match="pos_ned_m"):
        Airframe("coax", pos_ned_m=(0.0, float("nan"), 0.0))
    af = Airframe("coax")
    before = af.truth()
    with pytest.raises(TypeError):
        af.set_actuators((0.5, 0.5, 0.0, 0.0))  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        af.set_wind((1.0, 2.0), 0.0)
    with pytest.raises(ValueError):
        af.set_wind((1.0, 2.0, 0.0), -1.0)
    with pytest.raises(ValueError):
        af.step(-1)
    after = af.truth()
    assert after.t_us == before.t_us
    assert np.array_equal(after.pos_ned_m, before.pos_ned_m)


def test_wind_pushes_a_hovering_helicopter_downwind(trim: dict) -> None:
    af = hovering(trim, wind_ned_mps=(0.0, 2.0, 0.0))
    af.step(round(1.0 / af.physics_dt_s))
    t = af.truth()
    assert t.vel_ned_mps[1] > 0.2
    assert abs(t.vel_ned_mps[0]) < 0.5 * t.vel_ned_mps[1]


def test_turbulence_is_seeded(trim: dict) -> None:
    def run(seed: int) -> np.ndarray:
        # JSBSim's Dryden turbulence is a field flown through: it needs an airspeed.
        af = hovering(trim, wind_ned_mps=(1.5, 0.0, 0.0), turbulence=3.0, seed=seed)
        af.step(round(1.0 / af.physics_dt_s))
        return af.truth().vel_ned_mps

    a, b, c = run(1), run(1), run(2)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.linalg.norm(a) > 1e-3


def test_varied_airframe_trims_and_hovers() -> None:
    var = AirframeVariation.sample(seed=11, spread=0.03)
    tr = hover_trim("coax", var)
    nominal = hover_trim("coax")
    assert tr["residual_n"] < 1e-6
    assert tr["motor_upper"] != pytest.approx(nominal["motor_upper"], rel=1e-3)
    # The trim cancels the servo offsets and the CG offset's moment; the airframe hangs a
    # little tilted and stays put.
    assert abs(tr["roll_rad"]) + abs(tr["pitch_rad"]) > 1e-4
    af = Airframe(
        "coax",
        variation=var,
        pos_ned_m=(0.0, 0.0, -2.0),
        roll_rad=tr["roll_rad"],
        pitch_rad=tr["pitch_rad"],
        initial_actuators=hover_frame(tr),
    )
    start = af.truth()
    af.step(round(3.0 / af.physics_dt_s))
    t = af.truth()
    assert np.max(np.abs(t.omega_frd_radps)) < 1e-3
    assert np.linalg.norm(t.vel_ned_mps) < 0.005
    assert np.linalg.norm(t.pos_ned_m - start.pos_ned_m) < 0.01


def test_flybar_tilt_turns_with_the_body_in_yaw() -> None:
    """Free fall, rotors off, the body rolling and yawing (torque-free, so p and q wander): the
    bar's tilt in body axes is what its gyroscope equation gives for the rates the body
    actually had, d(beta)/dt = -omega_xy - (omega x beta)_xy - beta/tau_bar; without the yaw
    rate's frame-rotation term the answer would be far off."""
    af = Airframe("coax", pos_ned_m=(0.0, 0.0, -300.0), initial_omega_frd_radps=(0.05, 0.0, 0.5))
    dt_s = af.physics_dt_s
    beta = np.zeros(2)
    beta_no_yaw = np.zeros(2)
    for _ in range(round(6.0 / dt_s)):
        p, q, r = af.truth().omega_frd_radps  # the rates the step will see
        af.step()
        # The same ODE integrated independently (explicit, the model's order of updates).
        rate = np.array([-p + r * beta[1], -q - r * beta[0]]) - beta / TAU_BAR_S
        beta = beta + rate * dt_s
        beta_no_yaw = beta_no_yaw + (np.array([-p, -q]) - beta_no_yaw / TAU_BAR_S) * dt_s
    model = np.array(
        [af.property("fcs/flybar/beta-roll-rad"), af.property("fcs/flybar/beta-pitch-rad")]
    )
    assert abs(af.truth().omega_frd_radps[0] - 0.05) > 0.05  # the rates did change
    assert model == pytest.approx(beta, abs=2e-4)
    assert np.max(np.abs(model - beta_no_yaw)) > 0.01


def test_a_tipped_over_helicopter_comes_to_rest_on_its_structure() -> None:
    """Dropped rolled 57 deg and rolling, motors off: it lands on a skid and the rotor rim,
    reports ground contact and comes to rest lying tilted, without numerical trouble."""
    af = Airframe(
        "coax", pos_ned_m=(0.0, 0.0, -0.3), roll_rad=1.0, initial_omega_frd_radps=(2.0, 0.0, 0.0)
    )
    af.step(round(1.0 / af.physics_dt_s))
    t = af.truth()
    assert t.on_ground
    assert np.all(np.isfinite(t.pos_ned_m))
    assert np.linalg.norm(t.vel_ned_mps) < 1e-3 and np.linalg.norm(t.omega_frd_radps) < 1e-2
    roll = quat_to_euler(t.q_ned_frd)[0]
    assert abs(roll) > math.radians(20.0)  # lying on its side, not back on its skids
    assert -0.3 < t.pos_ned_m[2] < 0.0  # CG above the floor
