"""The ``actuators:`` section: a list of declared roles, or the paper's mapping; each mistake a
sentence naming the actuator's key (hil/config/actuators.py)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from drivers.models.v90 import RATED_SPEED_RAD_S
from hil.bench.layout import actuator_set, feedback_layout, roles, row_layout
from hil.config.actuators import to_data
from hil.config.checks import validate
from hil.config.loader import load_config, resolve
from hil.errors import ConfigError
from plant.actuator_kinds import Rudder, Thruster, TunnelThruster
from plant.actuators import BENCH_RUDDER
from plant.propeller import PropellerParams

pytestmark = pytest.mark.unit

V90 = {"url": "emu://v90", "limits": {"max_speed_rad_s": 250.0}}
SM150 = {"url": "emu://sm150", "limits": {"angle_rad": 0.5}}


def _twin(**port: Any) -> dict[str, Any]:
    return {"actuators": [
        {"name": "port", "kind": "propeller", "y_m": -0.4, **port},
        {"name": "starboard", "kind": "thruster", "device": "stbd_drive", "y_m": 0.4,
         "params": {"diameter_m": 0.25}}],
        "devices": {"port": V90, "stbd_drive": {"url": "emu://v90"}}}


def test_a_list_declares_each_actuator_its_device_place_physics_and_limits() -> None:
    config = resolve(_twin())
    port, starboard = actuator_set(config)
    assert isinstance(port, Thruster) and isinstance(starboard, Thruster)
    assert port.axis == (1.0, 0.0, 0.4) and starboard.axis == (1.0, 0.0, -0.4)
    assert starboard.params == PropellerParams(diameter_m=0.25)
    # the setpoint range is the device's limit; a device without one gives the V90's rated
    assert (port.setpoint_min, port.setpoint_max) == (-250.0, 250.0)
    assert (starboard.setpoint_min, starboard.setpoint_max) == (
        -RATED_SPEED_RAD_S, RATED_SPEED_RAD_S)
    assert [(r.actuator, r.device, r.signal) for r in roles(config)] == [
        ("port", "port", "speed_rad_s"), ("starboard", "stbd_drive", "speed_rad_s")]
    assert feedback_layout(config).names == ("port_speed_rad_s", "starboard_speed_rad_s")
    layout = row_layout(config)
    assert layout.names[-8:] == (
        "port_speed_sp_rad_s", "port_speed_rad_s", "starboard_speed_sp_rad_s",
        "starboard_speed_rad_s", "lateness_us", "port_latency_us", "stbd_drive_latency_us",
        "exchange_us")
    assert "tau_v" not in layout.names  # two thrusters ahead: no sway force to record


def test_limits_narrower_than_the_device_s_are_taken_wider_ones_refused() -> None:
    config = resolve(_twin(limits={"min": -100.0, "max": 200.0}))
    port = actuator_set(config)[0]
    assert (port.setpoint_min, port.setpoint_max) == (-100.0, 200.0)
    with pytest.raises(ConfigError, match=r"'actuators.port.limits' must be within the device "
                                          r"port's own limit \+-250 rad/s"):
        resolve(_twin(limits={"min": -100.0, "max": 300.0}))


def test_a_set_with_a_sideways_actuator_records_the_sway_force() -> None:
    config = resolve({"actuators": [
        {"name": "propeller", "kind": "propeller"}, {"name": "rudder", "kind": "rudder"},
        {"name": "bow", "kind": "tunnel_thruster", "x_m": 1.2}],
        "devices": {"propeller": V90, "rudder": SM150, "bow": {"url": "emu://v90"}}})
    built = actuator_set(config)
    assert isinstance(built[1], Rudder) and built[1].setpoint_max == 0.5
    assert isinstance(built[2], TunnelThruster) and built[2].axis == (0.0, 1.0, 1.2)
    assert "tau_v" in row_layout(config).names


@pytest.mark.parametrize(("data", "message"), [
    ({"actuators": {"name": "x"}}, "'actuators.name' must be one of the keys"),
    ({"actuators": []}, "'actuators' must be a non-empty list of actuators"),
    ({"actuators": [{"name": "port", "kind": "azimuth"}]},
     r"'actuators.port.kind' must be a registered actuator kind \(no actuator kind 'azimuth' "
     r"is registered \(entry points hil.actuators: .*tunnel_thruster"),
    ({"actuators": [{"name": "port"}]}, "'actuators.port.kind' must be given"),
    ({"actuators": [{"name": "port side", "kind": "propeller"}]},
     "'actuators.port side.name' must be a plain name"),
    ({"actuators": [{"name": "a", "kind": "propeller"}, {"name": "a", "kind": "rudder"}]},
     "'actuators.a.name' must be a name no other actuator has"),
    ({"actuators": [{"name": "a", "kind": "propeller", "params": {"diameter": 1}}]},
     "'actuators.a.params.diameter' must be one of the keys"),
    ({"actuators": [{"name": "r", "kind": "rudder", "direction_rad": 0.5}]},
     r"'actuators.r' must be a declaration its kind rudder accepts \(.*direction_rad"),
    ({"actuators": [{"name": "a", "kind": "propeller", "limits": {"min": 1.0, "max": 2.0}}]},
     r"'actuators.a' must be a declaration its kind propeller accepts \(.*must hold the safe "
     r"setpoint 0"),
    ({"actuators": [{"name": "port", "kind": "propeller", "device": "drive9"}],
      "devices": {"port": V90}},
     r"'actuators.port.device' must be the name of a device under devices: \(port\), "
     r"got 'drive9'"),
    ({"actuators": [{"name": "a", "kind": "propeller", "device": "d"},
                    {"name": "b", "kind": "propeller", "device": "d"}],
      "devices": {"d": V90}},
     r"'actuators.b.device' must be a device no other actuator uses \(a already does\)"),
    ({"actuators": [{"name": "port", "kind": "propeller"}],
      "devices": {"port": V90, "sonar": V90}},
     r"'devices.sonar' must be the device of one of the actuators \(port\)"),
    ({"devices": {"port": V90}},
     "'devices.port' must be one of the paper's actuators' devices, propeller or rudder"),
])
def test_each_mistake_is_one_sentence_naming_its_key(data: dict[str, Any],
                                                     message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        resolve(data)


def test_the_paper_s_mapping_is_the_default_set_and_its_data_round_trips() -> None:
    default, spelled = resolve({}), resolve({"actuators": {"propeller": {}}})
    assert default.actuators == spelled.actuators
    propeller, rudder = actuator_set(default)
    assert (propeller.name, rudder.name) == ("propeller", "rudder")
    assert rudder.params == BENCH_RUDDER and propeller.setpoint_max == RATED_SPEED_RAD_S
    travelled = resolve({"devices": {"propeller": V90, "rudder": SM150}})
    assert actuator_set(travelled)[1].params.max_angle_rad == 0.5  # the device's travel
    assert to_data(travelled.actuators) == to_data(default.actuators)  # the travel is derived
    declared = resolve(_twin(limits={"min": -100.0, "max": 200.0}))
    again = resolve({**_twin(), "actuators": to_data(declared.actuators)})
    assert again.actuators == declared.actuators
    assert all(math.isfinite(a.setpoint_max) for a in actuator_set(again))


def test_the_paper_s_actuators_take_their_bounds_from_their_devices() -> None:
    slow = resolve({"devices": {"propeller": {"url": "emu://v90",
                                              "limits": {"max_speed_rad_s": 200.0}},
                                "rudder": {"url": "emu://sm150"}}})
    propeller, rudder = slow.actuators.decls
    assert slow.actuators.device_of("rudder") == "rudder"
    assert (propeller.kind, rudder.kind) == ("propeller", "rudder")
    assert slow.actuators.paper is not None
    assert (propeller.params, rudder.params) == (slow.actuators.paper.propeller,
                                                 slow.actuators.paper.rudder)
    assert (propeller.device, propeller.setpoint_min, propeller.setpoint_max) == (
        "propeller", -200.0, 200.0)
    assert (rudder.device, rudder.setpoint_min, rudder.setpoint_max) == ("rudder", None, None)
    alone = resolve({"devices": {"rudder": {"url": "emu://sm150"}}}).actuators.decls[0]
    assert (alone.setpoint_min, alone.setpoint_max) == (-RATED_SPEED_RAD_S, RATED_SPEED_RAD_S)


@pytest.mark.parametrize(("devices", "message"), [
    ({"rudder": {"url": "emu://sm150", "limits": {"angle_rad": 1.6}}},
     "'devices.rudder.limits.angle_rad' must be a travel the rudder's physics accepts (rudder "
     "max_angle_rad must be < pi/2, got 1.6), got 1.6"),
    ({"thruster": {"url": "emu://v90"}},
     "'devices.thruster' must be one of the paper's actuators' devices, propeller or rudder (or "
     "declare the vehicle's actuators as a list under actuators:), got 'thruster'"),
])
def test_the_paper_s_mapping_refuses_a_device_it_cannot_drive_in_one_sentence(
        devices: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        resolve({"devices": devices})
    assert str(caught.value) == message


def test_hil_check_refuses_two_drives_whose_db_bytes_overlap_on_one_plc() -> None:
    twin = Path(__file__).resolve().parents[1] / "bench_configs" / "v90x2_s7.yaml"
    validate(load_config(twin))
    moved = [f"devices.starboard.tags.command.{tag}.db=10"
             for tag in ("pc_heartbeat", "control_word", "speed_rad_s")]
    with pytest.raises(ConfigError, match=r"'devices.starboard.tags' must be clear of "
                                          r"devices.port.tags on the same PLC"):
        validate(load_config(twin, moved))
