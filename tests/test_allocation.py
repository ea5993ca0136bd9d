"""Allocation: any demand gives an in-limit setpoint; the forward map undoes the inverse."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.allocation import Allocation
from controller.allocators import Allocator, PerAxisAllocator
from drivers.models.v90 import RATED_SPEED_RAD_S
from hil.bench.actuation import build_allocation
from hil.config.loader import Config, resolve
from plant import propeller, rudder
from plant.actuators import BENCH_RUDDER, ActuatorSpec
from plant.propeller import PropellerParams
from plant.rudder import RudderParams

pytestmark = pytest.mark.unit

ALLOC = Allocation(max_speed_rad_s=200.0, max_angle_rad=0.5)
anything = st.floats(allow_nan=True, allow_infinity=True)  # includes huge, NaN, inf, -0.0
FAST = settings(max_examples=250, deadline=None)


@FAST
@given(tau_u=anything, tau_r=anything, u=anything)
def test_no_demand_gives_an_out_of_limit_or_non_finite_setpoint(
        tau_u: float, tau_r: float, u: float) -> None:
    speed, angle = ALLOC.setpoints(tau_u, tau_r, u)
    assert math.isfinite(speed) and abs(speed) <= ALLOC.max_speed_rad_s
    assert math.isfinite(angle) and abs(angle) <= ALLOC.max_angle_rad


@FAST
@given(bad=st.sampled_from([math.nan, math.inf, -math.inf]), other=anything)
def test_a_non_finite_demand_or_speed_gives_the_safe_value(bad: float, other: float) -> None:
    assert ALLOC.speed_setpoint(bad) == 0.0
    assert ALLOC.angle_setpoint(bad, 1.0) == 0.0
    assert ALLOC.angle_setpoint(other, bad) == 0.0


@FAST
@given(fraction=st.floats(-1.0, 1.0))
def test_thrust_inside_the_reachable_range_is_reproduced(fraction: float) -> None:
    astern, ahead = ALLOC.thrust_range_n()
    tau_u = fraction * (ahead if fraction >= 0 else -astern)
    speed = ALLOC.speed_setpoint(tau_u)
    assert ALLOC.thrust_n(speed) == pytest.approx(tau_u, rel=1e-9, abs=1e-9)


@FAST
@given(fraction=st.floats(-1.0, 1.0),
       u=st.floats(0.3, 5.0) | st.floats(-5.0, -0.3))
def test_moment_inside_the_reachable_range_at_u_is_reproduced(fraction: float, u: float) -> None:
    tau_r = fraction * ALLOC.moment_limit_nm(u)
    angle = ALLOC.angle_setpoint(tau_r, u)
    assert ALLOC.yaw_moment_nm(angle, u) == pytest.approx(tau_r, rel=1e-9, abs=1e-9)


@FAST
@given(excess=st.floats(1.0001, 1e300), sign=st.sampled_from([-1.0, 1.0]), u=st.floats(0.3, 5))
def test_demands_beyond_reach_saturate_at_the_limit_with_their_sign(
        excess: float, sign: float, u: float) -> None:
    astern, ahead = ALLOC.thrust_range_n()
    tau_u = sign * excess * (ahead if sign > 0 else -astern)
    assert ALLOC.speed_setpoint(tau_u) == sign * ALLOC.max_speed_rad_s
    tau_r = sign * excess * ALLOC.moment_limit_nm(u)
    assert ALLOC.angle_setpoint(tau_r, u) == sign * ALLOC.max_angle_rad


def test_the_plant_physics_is_the_propeller_and_rudder_maps() -> None:
    """Values written from the models' formulas (plant/propeller.py, plant/rudder.py):
    T = rho D^4 K_T n|n| (1 - t_d) ahead, N = 1/2 rho A C_La x_r u|u| delta with delta
    clipped at the stall angle."""
    p, r = PropellerParams(diameter_m=0.25), RudderParams(area_m2=0.1)
    physics = ActuatorSpec(p, r)
    n = 150.0 / (2 * math.pi)
    thrust = 1025.0 * 0.25**4 * 0.33 * n * n * (1 - 0.10)
    moment = 0.5 * 1025.0 * 0.1 * 2.1 * 0.9 * 1.0 * 0.2
    assert physics.forces(150.0, 0.2, 1.0) == pytest.approx((thrust, moment), rel=1e-12)
    assert thrust == pytest.approx(677.74, abs=0.01) and moment == pytest.approx(19.37, abs=0.01)
    # beyond the 0.61 rad stall the moment stays at the stall angle's, astern it reverses
    stalled = 0.5 * 1025.0 * 0.1 * 2.1 * 0.9 * 0.25 * 0.61
    assert physics.forces(0.0, 0.9, 0.5)[1] == pytest.approx(stalled, rel=1e-12)
    assert physics.forces(0.0, 0.2, -1.0)[1] == pytest.approx(-moment, rel=1e-12)
    assert physics.forces(0.0, 0.0, 0.0) == (0.0, 0.0)
    for speed, angle, u in [(150.0, 0.2, 1.0), (-80.0, -0.4, 0.5)]:
        assert physics.forces(speed, angle, u) == (
            propeller.thrust_n(speed, p), rudder.yaw_moment_nm(angle, u, r))


@FAST
@given(fraction_u=st.floats(-1.0, 1.0), fraction_r=st.floats(-1.0, 1.0), u=st.floats(0.3, 5.0))
def test_the_plant_physics_undoes_the_allocation_in_reach(
        fraction_u: float, fraction_r: float, u: float) -> None:
    physics = ActuatorSpec(PropellerParams(diameter_m=0.25), RudderParams(area_m2=0.1))
    alloc = Allocation(physics.propeller, physics.rudder, 200.0, 0.5)
    astern, ahead = alloc.thrust_range_n()
    tau_u = fraction_u * (ahead if fraction_u >= 0 else -astern)
    tau_r = fraction_r * alloc.moment_limit_nm(u)
    thrust, moment = physics.forces(*alloc.setpoints(tau_u, tau_r, u), u)
    assert thrust == pytest.approx(tau_u, rel=1e-9, abs=1e-9)
    assert moment == pytest.approx(tau_r, rel=1e-9, abs=1e-9)


def test_the_angle_limit_never_exceeds_the_rudder_travel_or_stall() -> None:
    r = RudderParams(max_angle_rad=0.4)
    assert Allocation(rudder=r, max_angle_rad=1.2).max_angle_rad == 0.4
    assert Allocation(rudder=r, max_angle_rad=0.1).max_angle_rad == 0.1
    with pytest.raises(ValueError, match="max_speed_rad_s"):
        Allocation(max_speed_rad_s=math.nan)
    with pytest.raises(ValueError, match="max_angle_rad"):
        Allocation(max_angle_rad=-0.1)


def _limits(alloc: Allocator, name: str) -> tuple[float, float]:
    a = alloc.actuators.by_name(name)
    return a.setpoint_min, a.setpoint_max


def _legacy(config: Config) -> Allocation:
    """The bench's allocation as it was built before the actuators were declared roles: the
    section's physics (its rudder travel the device's) inverted within the propeller device's
    speed limit, the V90's rated speed without one."""
    assert config.actuators.paper is not None
    propeller = config.devices.get("propeller")
    speed = (RATED_SPEED_RAD_S if propeller is None
             else propeller.options.limits.max_speed_rad_s)  # type: ignore[attr-defined]
    return Allocation(config.actuators.paper.propeller, config.actuators.paper.rudder, speed)


def test_built_from_the_config_sections_and_device_limits() -> None:
    moment_rudder = RudderParams.for_moment_limit(400.0, 1.0)
    given = {k: v for k, v in dataclasses.asdict(moment_rudder).items() if k != "max_angle_rad"}
    config = resolve({"actuators": {"rudder": given}, "devices": {
        "propeller": {"url": "emu://v90", "limits": {"max_speed_rad_s": 250.0}},
        "rudder": {"url": "emu://sm150", "limits": {"angle_rad": 0.3}}}})
    alloc = build_allocation(config)
    assert isinstance(alloc, PerAxisAllocator)  # the paper's set: its exact per-axis inverse
    assert _limits(alloc, "propeller") == (-250.0, 250.0)
    assert _limits(alloc, "rudder") == (-0.3, 0.3)
    # the rudder's physics is the section's, its travel the device's (given once)
    assert alloc.actuators.by_name("rudder").params == dataclasses.replace(
        moment_rudder, max_angle_rad=0.3)
    # a section given as plain mappings, and no devices: the defaults
    plain_config = resolve({"actuators": {"propeller": {"diameter_m": 0.3}}})
    plain = build_allocation(plain_config)
    assert plain.actuators.by_name("propeller").params == PropellerParams(diameter_m=0.3)
    assert _limits(plain, "propeller") == (-RATED_SPEED_RAD_S, RATED_SPEED_RAD_S)
    assert _limits(plain, "rudder")[1] == RudderParams().effective_limit_rad
    assert Allocation().max_speed_rad_s == math.inf  # no drive limit unless one is given


@settings(max_examples=300, deadline=None)
@given(st.floats(-2e3, 2e3), st.floats(-1e3, 1e3), st.floats(-3.0, 3.0))
def test_the_paper_s_declared_set_gives_today_s_setpoints_bit_for_bit(
        tau_u: float, tau_r: float, u: float) -> None:
    for config in _PAPER_CONFIGS:
        assert build_allocation(config).setpoints(tau_u, tau_r, u) == _legacy(
            config).setpoints(tau_u, tau_r, u)


def test_the_default_bench_rudder_reaches_the_papers_yaw_moment_limit_at_u_d() -> None:
    alloc = build_allocation(resolve({}))
    rudder = alloc.actuators.by_name("rudder")
    assert rudder.params == BENCH_RUDDER
    assert resolve({}).actuators.paper == ActuatorSpec()
    assert abs(rudder.forces(rudder.setpoint_max, 1.0)[2]) == pytest.approx(400.0, rel=1e-9)
    assert alloc.setpoints(0.0, 400.0, 1.0)[1] == pytest.approx(rudder.setpoint_max)
    # the plant's own default rudder would give a twentieth of it
    assert Allocation().moment_limit_nm(1.0) < 20.0


def test_the_shipped_bench_config_gives_its_device_limits_to_the_allocation() -> None:
    from pathlib import Path

    from hil.config.loader import load_config

    path = Path(__file__).resolve().parents[1] / "bench_configs" / "v90_sm150.yaml"
    config = load_config(path, ["devices.propeller.limits.max_speed_rad_s=200.0",
                                "devices.rudder.limits.angle_rad=0.4"])
    alloc = build_allocation(config)
    assert (_limits(alloc, "propeller")[1], _limits(alloc, "rudder")[1]) == (200.0, 0.4)
    assert alloc.setpoints(1e6, -1e6, 1.0) == (200.0, -0.4)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"max_speed_rad_s": 0.0}, "allocation max_speed_rad_s must be a positive finite number, "
                               "got 0.0"),
    ({"max_angle_rad": 0.0}, "allocation max_angle_rad must be a positive finite number, "
                             "got 0.0"),
    # only the speed limit may be infinite (no limit but the drive's)
    ({"max_angle_rad": math.inf}, "allocation max_angle_rad must be a positive finite number, "
                                  "got inf"),
    ({"max_speed_rad_s": -math.inf}, "allocation max_speed_rad_s must be a positive finite "
                                     "number, got -inf"),
])
def test_a_limit_that_is_not_positive_and_finite_is_refused_naming_it(
        kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError) as err:
        Allocation(**kwargs)  # type: ignore[arg-type]
    assert str(err.value) == message
    assert Allocation(max_speed_rad_s=math.inf).max_speed_rad_s == math.inf


def test_the_forward_maps_use_the_allocation_s_own_propeller_and_rudder() -> None:
    """T = rho D^4 K_T n|n| (1 - t_d) at D = 0.25 m (not the default 0.20 m), n = 150 / 2 pi;
    N = 1/2 rho A C_La x_r u|u| delta at A = 0.1 m^2 (values as in the physics test)."""
    alloc = Allocation(PropellerParams(diameter_m=0.25), RudderParams(area_m2=0.1))
    n = 150.0 / (2 * math.pi)
    assert alloc.thrust_n(150.0) == pytest.approx(1025.0 * 0.25**4 * 0.33 * n * n * 0.9,
                                                  rel=1e-12)
    assert alloc.yaw_moment_nm(0.2, 1.0) == pytest.approx(0.5 * 1025.0 * 0.1 * 2.1 * 0.9 * 0.2,
                                                          rel=1e-12)


_PAPER_CONFIGS = (
    resolve({}),
    resolve({"devices": {"propeller": {"url": "emu://v90", "limits": {"max_speed_rad_s": 250.0}},
                         "rudder": {"url": "emu://sm150", "limits": {"angle_rad": 0.3}}}}),
    resolve({"actuators": {"propeller": {"diameter_m": 0.25}, "rudder": {"area_m2": 0.3}},
             "devices": {"rudder": {"url": "emu://sm150", "limits": {"angle_rad": 0.5}}}}),
)
"""The paper's set as configs spell it: defaults, both devices' limits, one device only."""
