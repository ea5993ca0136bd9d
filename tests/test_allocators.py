"""Allocation from a declared actuator set: the paper's set gives today's setpoints bit for
bit; every set meets a reachable demand to 1e-9 through the forward map of its setpoints;
beyond reach the priorities of controller.allocators hold (hand-derived values); no demand
gives a setpoint out of limits; a kind from another package is allocated."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from conftest import RegisterEntryPoint
from hypothesis import example, given, settings
from hypothesis import strategies as st
from legacy_allocation import LegacyAllocation

from controller.allocation import Allocation
from controller.allocators import (
    PerAxisAllocator,
    PrioritisedAllocator,
    allocator_for,
    is_per_axis,
)
from plant import actuator_registry, propeller, tunnel
from plant.actuator import Actuator
from plant.actuator_kinds import Rudder, Thruster, TunnelThruster
from plant.actuators import BENCH_RUDDER, ActuatorSpec
from plant.propeller import PropellerParams
from plant.rudder import RudderParams

pytestmark = pytest.mark.unit

FAST = settings(max_examples=300, deadline=None)
anything = st.floats(allow_nan=True, allow_infinity=True)  # NaN, inf, huge, -0.0
W = 300.0    # rad/s, the thrusters' speed limit
B = 0.3      # m, the twin thrusters' half spacing
X_BOW = 0.8  # m, the tunnel thruster's place


def twin() -> list[Actuator]:
    return [Thruster("port", y_m=-B, setpoint_min=-W, setpoint_max=W),
            Thruster("starboard", y_m=B, setpoint_min=-W, setpoint_max=W)]


def over() -> list[Actuator]:
    return [Thruster("propeller", setpoint_min=-W, setpoint_max=W),
            Rudder("rudder", BENCH_RUDDER), TunnelThruster("bow", x_m=X_BOW)]


def quad() -> list[Actuator]:
    return [*twin(), Rudder("rudder", BENCH_RUDDER), TunnelThruster("bow", x_m=X_BOW)]


SETS = {"twin": twin, "over": over, "quad": quad}
T_AHEAD = propeller.thrust_n(W)     # N, one thruster's most ahead
T_ASTERN = -propeller.thrust_n(-W)  # N, one thruster's most astern (a magnitude)


def bits(x: float) -> str:
    return x.hex()


def same_bits(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return len(a) == len(b) and all(bits(x) == bits(y) for x, y in zip(a, b, strict=True))


def same_value(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    """Equal as numbers (0.0 == -0.0), NaN where NaN (inf * 0 at an overflowing u)."""
    return all(x == y or (x != x and y != y) for x, y in zip(a, b, strict=True))


# -- the paper's set: today's Allocation, bit for bit --------------------------------------------

PAPER_CASES = [
    (PropellerParams(), BENCH_RUDDER, math.inf, None),
    (PropellerParams(), BENCH_RUDDER, 314.159, 0.5),
    (PropellerParams(diameter_m=0.3, k_t_reverse=0.1), RudderParams(area_m2=0.1), 150.0, 0.3),
]


@FAST
@given(tau_u=anything | st.floats(-3000.0, 3000.0), tau_r=anything | st.floats(-800.0, 800.0),
       u=anything | st.floats(-3.0, 3.0), case=st.sampled_from(PAPER_CASES))
def test_the_papers_set_gives_todays_setpoints_bit_for_bit(
        tau_u: float, tau_r: float, u: float,
        case: tuple[PropellerParams, RudderParams, float, float | None]) -> None:
    legacy, new = LegacyAllocation(*case), Allocation(*case)
    expected = legacy.setpoints(tau_u, tau_r, u)
    assert same_bits(new.setpoints(tau_u, tau_r, u), expected)
    assert same_bits((new.speed_setpoint(tau_u), new.angle_setpoint(tau_r, u)), expected)
    assert same_bits(new.allocator.setpoints(tau_u, tau_r, u), expected)
    built = allocator_for(ActuatorSpec(case[0], case[1]).actuator_set(
        case[2], case[3] if case[3] is None else min(case[3], case[1].effective_limit_rad)))
    assert isinstance(built, PerAxisAllocator)
    assert same_bits(built.setpoints(tau_u, tau_r, u), expected)
    assert same_bits(new.thrust_range_n(), legacy.thrust_range_n())
    assert same_bits((new.moment_limit_nm(u),), (legacy.moment_limit_nm(u),))
    speed, angle = expected
    applied = new.allocator.applied(expected, u)  # a sum from 0.0: -0.0 comes out as 0.0
    assert same_value((applied[0], applied[2]),
                      (legacy.thrust_n(speed), legacy.yaw_moment_nm(angle, u)))
    assert applied[1] == 0.0  # the paper's set pushes nothing sideways


def test_the_papers_set_keeps_its_attributes() -> None:
    a = Allocation(max_speed_rad_s=200.0, max_angle_rad=0.5)
    assert (a.max_speed_rad_s, a.max_angle_rad) == (200.0, 0.5)
    assert a.actuators.names == ("propeller", "rudder")
    assert a.actuators.limits == ((-200.0, 200.0), (-0.5, 0.5))
    assert is_per_axis(a.actuators) and not is_per_axis(over()) and not is_per_axis(twin())


# -- any set: reachable demands are met -----------------------------------------------------------


def reachable_demand(actuators: list[Actuator], fractions: list[float], u: float
                     ) -> tuple[float, float, float]:
    """(tau_u, tau_r, scale): the surge force and yaw moment of efforts at ``fractions`` of
    each actuator's range, and the size of the set's forces (for the tolerance)."""
    x = n = scale = 0.0
    for a, f in zip(actuators, fractions, strict=True):
        lo, hi = a.effort_range
        e = f * (hi if f > 0 else -lo)
        cx, _, cn = a.column(u)
        x += cx * e
        n += cn * e
        scale = max(scale, abs(cx) * max(-lo, hi), abs(cn) * max(-lo, hi))
    return x, n, scale


@FAST
@given(which=st.sampled_from(sorted(SETS)), u=st.floats(-2.5, 2.5),
       fractions=st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4))
def test_a_reachable_demand_is_met_to_1e9_by_the_forward_map_of_the_setpoints(
        which: str, u: float, fractions: list[float]) -> None:
    actuators = SETS[which]()
    tau_u, tau_r, scale = reachable_demand(actuators, fractions[:len(actuators)], u)
    alloc = allocator_for(actuators)
    assert isinstance(alloc, PrioritisedAllocator)
    sp = alloc.setpoints(tau_u, tau_r, u)
    x, _, n = alloc.applied(sp, u)
    assert x == pytest.approx(tau_u, rel=1e-9, abs=1e-9 * scale)
    assert n == pytest.approx(tau_r, rel=1e-9, abs=1e-9 * scale)


@FAST
@given(u=st.floats(0.3, 2.5) | st.floats(-2.5, -0.3), fu=st.floats(-1.0, 1.0),
       fr=st.floats(-1.0, 1.0))
def test_the_papers_set_meets_a_reachable_demand_to_1e9(u: float, fu: float, fr: float) -> None:
    paper = Allocation(max_speed_rad_s=W).allocator
    tau_u, tau_r, scale = reachable_demand(list(paper.actuators), [fu, fr], u)
    x, y, n = paper.applied(paper.setpoints(tau_u, tau_r, u), u)
    assert x == pytest.approx(tau_u, rel=1e-9, abs=1e-9 * scale) and y == 0.0
    assert n == pytest.approx(tau_r, rel=1e-9, abs=1e-9 * scale)


@FAST
@given(which=st.sampled_from(sorted(SETS)), tau_u=anything, tau_r=anything, u=anything)
def test_no_demand_gives_a_setpoint_out_of_limits_or_non_finite(
        which: str, tau_u: float, tau_r: float, u: float) -> None:
    alloc = allocator_for(SETS[which]())
    sp = alloc.setpoints(tau_u, tau_r, u)
    assert len(sp) == len(alloc.actuators)
    for a, s in zip(alloc.actuators, sp, strict=True):
        assert math.isfinite(s) and a.setpoint_min <= s <= a.setpoint_max, (a, s)
    if not math.isfinite(u):
        assert sp == alloc.safe_setpoints


def least_effort(actuators: list[Actuator], q: list[float], x: float, n: float, u: float
                 ) -> float:
    """The least ``sum q e^2`` over the efforts within their ranges that give (x, n) at u,
    by brute force: every choice of free, lower and upper actuators, the free ones by the
    weighted minimum-norm solution (numpy), kept when it meets (x, n) to 1e-9 of the largest
    force and the bounds: a looser match lets a cheaper wrong choice through."""
    cols = [a.column(u) for a in actuators]
    lo = [a.effort_range[0] for a in actuators]
    hi = [a.effort_range[1] for a in actuators]
    scale = max(max(abs(c[0]), abs(c[2])) * max(-l, h) for c, l, h in zip(cols, lo, hi,
                                                                        strict=True))
    best = math.inf
    for choice in itertools.product((0, -1, 1), repeat=len(actuators)):
        e = [lo[i] if c < 0 else hi[i] if c > 0 else 0.0 for i, c in enumerate(choice)]
        free = [i for i, c in enumerate(choice) if c == 0]
        r = np.array([x - sum(cols[i][0] * e[i] for i in range(len(e))),
                      n - sum(cols[i][2] * e[i] for i in range(len(e)))])
        if free:
            cf = np.array([[cols[i][0] for i in free], [cols[i][2] for i in free]])
            qinv = np.diag([1.0 / q[i] for i in free])
            # free columns that nearly vanish (a rudder at u ~ 0) overflow pinv into
            # non-finite efforts, which the bounds below reject: that choice is no answer
            with np.errstate(over="ignore", invalid="ignore"):
                lam = np.linalg.pinv(cf @ qinv @ cf.T) @ r
                for k, i in enumerate(free):
                    e[i] = float((qinv @ cf.T @ lam)[k])
        if not all(lo[i] - 1e-9 * (hi[i] - lo[i]) <= e[i] <= hi[i] + 1e-9 * (hi[i] - lo[i])
                   for i in range(len(e))):
            continue
        got_x = sum(c[0] * v for c, v in zip(cols, e, strict=True))
        got_n = sum(c[2] * v for c, v in zip(cols, e, strict=True))
        if abs(got_x - x) <= 1e-9 * scale and abs(got_n - n) <= 1e-9 * scale:
            best = min(best, sum(qi * v * v for qi, v in zip(q, e, strict=True)))
    return best


@FAST
@given(which=st.sampled_from(sorted(SETS)), u=st.floats(-2.5, 2.5),
       fractions=st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4),
       excess=st.sampled_from([1.0, 1.0, 3.0]))
# beyond reach at u = 1e-4 m/s, the rudder's 4e-6 N m is no reason to put it on its stop
@example(which="over", u=1e-4, fractions=[1.0, 0.0, 1.0, 0.0], excess=3.0)
# an oracle that took forces within 1e-7 of scale for equal found a choice 2e-7 cheaper here
@example(which="quad", u=0.00390625, fractions=[0.0, 1.0, 0.0, 0.0], excess=3.0)
def test_the_efforts_are_the_least_that_give_the_allocated_forces(
        which: str, u: float, fractions: list[float], excess: float) -> None:
    """Least effort (step 3), inside reach and at the saturated ends alike, against an
    oracle that knows nothing of the active-set method."""
    actuators = SETS[which]()
    tau_u, tau_r, _ = reachable_demand(actuators, fractions[:len(actuators)], u)
    alloc = PrioritisedAllocator(actuators)
    e = alloc.efforts(excess * tau_u, excess * tau_r, u)
    assert e is not None
    cols = [a.column(u) for a in actuators]
    x = sum(c[0] * v for c, v in zip(cols, e, strict=True))
    n = sum(c[2] * v for c, v in zip(cols, e, strict=True))
    q = [a.weight / max(-a.effort_range[0], a.effort_range[1]) ** 2 for a in actuators]
    cost = sum(qi * v * v for qi, v in zip(q, e, strict=True))
    least = least_effort(actuators, q, x, n, u)
    assert math.isfinite(least)   # the oracle found the allocation's forces reachable
    assert cost <= least * (1 + 1e-7) + 1e-12


def test_a_non_finite_demand_counts_as_zero_in_its_axis() -> None:
    alloc = allocator_for(twin())
    assert alloc.setpoints(math.nan, 20.0, 1.0) == alloc.setpoints(0.0, 20.0, 1.0)
    assert alloc.setpoints(100.0, math.inf, 1.0) == alloc.setpoints(100.0, 0.0, 1.0)


# -- beyond reach: the priorities, against hand-derived values -------------------------------------


def test_twin_thrusters_yaw_by_differential_thrust() -> None:
    alloc = allocator_for(twin())
    port, stbd = alloc.setpoints(0.0, 30.0, 1.0)
    assert port > 0.0 > stbd  # port ahead, starboard astern: bow to starboard (+N)
    # equal weights, equal ranges: efforts +-N / (2 B), surge 0
    assert propeller.thrust_n(port) == pytest.approx(30.0 / (2 * B), rel=1e-12)
    assert propeller.thrust_n(stbd) == pytest.approx(-30.0 / (2 * B), rel=1e-12)


def test_twin_thrusters_beyond_reach_keep_yaw_before_surge() -> None:
    alloc = allocator_for(twin())
    # yaw out of reach: port full ahead, starboard full astern, whatever the surge asked
    sp = alloc.setpoints(200.0, 1e4, 1.0)
    assert sp == (W, -W)
    x, _, n = alloc.applied(sp, 1.0)
    assert n == pytest.approx(B * (T_AHEAD + T_ASTERN), rel=1e-12)
    assert x == pytest.approx(T_AHEAD - T_ASTERN, rel=1e-12)
    # surge out of reach, yaw within: the yaw is met, the surge is what is left
    sp = alloc.setpoints(1e4, 10.0, 1.0)
    x, _, n = alloc.applied(sp, 1.0)
    assert n == pytest.approx(10.0, rel=1e-9)
    assert x == pytest.approx(2 * T_AHEAD - 10.0 / B, rel=1e-9)
    assert sp[0] == W


def test_twin_thrusters_with_surge_first_keep_surge_before_yaw() -> None:
    alloc = allocator_for(twin(), priority=("surge", "yaw"))
    sp = alloc.setpoints(1e4, 10.0, 1.0)
    assert sp == (W, W)
    x, _, n = alloc.applied(sp, 1.0)
    assert x == pytest.approx(2 * T_AHEAD, rel=1e-12) and n == 0.0
    with pytest.raises(ValueError, match="priority"):
        PrioritisedAllocator(twin(), priority=("yaw", "sway"))  # type: ignore[arg-type]


def test_the_tunnel_thruster_gives_yaw_at_rest_where_the_rudder_has_none() -> None:
    alloc = allocator_for(over())
    prop_sp, angle, bow = alloc.setpoints(50.0, 20.0, 0.0)
    assert angle == 0.0  # no authority at rest: the rudder stays centred
    assert bow == pytest.approx(tunnel.speed_for_bollard_force(20.0 / X_BOW), rel=1e-12)
    x, y, n = alloc.applied((prop_sp, angle, bow), 0.0)
    assert (x, n) == (pytest.approx(50.0, rel=1e-12), pytest.approx(20.0, rel=1e-12))
    assert y == pytest.approx(20.0 / X_BOW, rel=1e-12)  # its sway force: a side effect
    # beyond the tunnel's reach at rest: it saturates, the surge is untouched
    prop_sp, angle, bow = alloc.setpoints(50.0, 1e3, 0.0)
    assert (angle, bow) == (0.0, alloc.actuators[2].setpoint_max)
    assert alloc.applied((prop_sp, angle, bow), 0.0)[0] == pytest.approx(50.0, rel=1e-12)


def test_a_saturated_actuator_hands_the_rest_to_the_others() -> None:
    """At u = 0.5 the rudder (100 N m of authority) would take a share of a 110 N m demand
    beyond its limit; redistributed, it sits at its stop and the tunnel thruster gives the
    remaining 10 N m."""
    alloc = allocator_for(over())
    u = 0.5
    rudder_max = BENCH_RUDDER.moment_gain * u * u * BENCH_RUDDER.effective_limit_rad
    assert rudder_max == pytest.approx(100.0, rel=1e-9)
    demand = rudder_max + 10.0
    _, angle, bow = alloc.setpoints(0.0, demand, u)
    assert angle == BENCH_RUDDER.effective_limit_rad
    eta = tunnel.effectiveness(u)
    assert bow == pytest.approx(tunnel.speed_for_bollard_force(10.0 / (X_BOW * eta)),
                                rel=1e-9)
    assert alloc.applied((0.0, angle, bow), u)[2] == pytest.approx(demand, rel=1e-12)


@pytest.mark.parametrize("tau_u", [0.0, 1e4, -1e4])
def test_the_yaw_shares_follow_the_authorities_whatever_the_surge(tau_u: float) -> None:
    """Least normalised effort: each actuator's usage e/E is in proportion to its authority
    at the present speed (the minimum of sum (e_i/E_i)^2 under sum c_i e_i = N), also when
    the surge demand is out of reach (the propeller at its stop)."""
    alloc = allocator_for(over())
    u = 1.0
    prop_sp, angle, bow = alloc.setpoints(tau_u, 50.0, u)
    assert prop_sp == (W if tau_u > 0 else -W if tau_u < 0 else 0.0)
    rudder_auth = BENCH_RUDDER.moment_gain * u * u * BENCH_RUDDER.effective_limit_rad
    bow_auth = X_BOW * tunnel.effectiveness(u) * tunnel.DEFAULT.rated_force_n
    usage_rudder = angle / BENCH_RUDDER.effective_limit_rad
    usage_bow = tunnel.bollard_force_n(bow) / tunnel.DEFAULT.rated_force_n
    assert usage_rudder / usage_bow == pytest.approx(rudder_auth / bow_auth, rel=1e-9)


def test_a_set_without_finite_limits_is_refused_by_the_constrained_allocation() -> None:
    with pytest.raises(ValueError, match="finite effort range"):
        PrioritisedAllocator([Thruster("a", y_m=-B), Thruster("b", y_m=B)])
    with pytest.raises(ValueError, match="per-axis"):
        PerAxisAllocator(twin())


# -- a kind from another package ------------------------------------------------------------------


def test_a_kind_registered_through_an_entry_point_is_built_and_allocated(
        entry_points: RegisterEntryPoint) -> None:
    entry_points(actuator_registry.GROUP, "force_fin", "actuator_fakes:ForceFin")
    fin = actuator_registry.build("force_fin", "fin", x_m=1.0)
    main = actuator_registry.build("propeller", "main", setpoint_min=-W, setpoint_max=W)
    alloc = allocator_for([main, fin])
    assert isinstance(alloc, PrioritisedAllocator)
    sp = alloc.setpoints(100.0, 5.0, 1.0)
    x, y, n = alloc.applied(sp, 1.0)
    assert x == pytest.approx(100.0, rel=1e-9) and n == pytest.approx(5.0, rel=1e-9)
    assert y == pytest.approx(5.0, rel=1e-9)  # at 45 deg through (1, 0): Y = N / x
    assert alloc.actuators.signals[1] == ("command", "1")
