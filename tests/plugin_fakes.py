"""Controller classes that break the contract, named by import path in tests
(``controller.name: "plugin_fakes:RaisesAtTick100"``; tests/ is on ``sys.path``)."""

from __future__ import annotations

import os

from controller.contract import ControllerSetup
from controller.guidance import GuidanceOutput
from controller.proposed import ProposedController
from controller.spec import ProposedGains
from plant.params import InputLimits, State, VehicleParams
from plant.paths import Path

FAULT_TICK = 100


class _Counting(ProposedController):
    """The proposed controller, counting its ticks."""

    def __init__(self, options: ProposedGains, setup: ControllerSetup) -> None:
        super().__init__(options, setup)
        self.ticks = 0

    def step(self, t: float, state: State) -> GuidanceOutput:
        out = super().step(t, state)
        self.ticks += 1
        return out


class RaisesAtTick100(_Counting):
    """Raises inside ``step`` at tick 100."""

    name = "raises_at_100"

    def step(self, t: float, state: State) -> GuidanceOutput:
        if self.ticks == FAULT_TICK:
            raise RuntimeError("the gain schedule ran out")
        return super().step(t, state)


class NonFiniteAtTick100(_Counting):
    """Returns a NaN yaw moment at tick 100."""

    name = "nan_at_100"

    def step(self, t: float, state: State) -> GuidanceOutput:
        out = super().step(t, state)
        if self.ticks == FAULT_TICK + 1:
            out.tau_r = float("nan")
        return out


class OldSignature(ProposedController):
    """Built the way controllers were before the contract: (spec, params, path, limits, dt)."""

    name = "old_signature"

    def __init__(self, spec: object, params: VehicleParams, path: Path,  # type: ignore[override]
                 limits: InputLimits, dt: float) -> None:
        raise AssertionError("never called: the contract check refuses the class first")


class NoOptions:
    """Has a step and a reset, but declares no options."""

    name = "no_options"
    diagnostics = ()

    def reset(self, t0: float, state: State, w0: float = 0.0) -> None: ...

    def step(self, t: float, state: State) -> None: ...


class RaisesInInit(ProposedController):
    """Keeps the contract's shape but fails while it is built."""

    name = "raises_in_init"

    def __init__(self, options: ProposedGains, setup: ControllerSetup) -> None:
        raise ValueError("no gain table for this vehicle")


PARENT_PID = "HIL_TEST_PARENT_PID"
"""The environment variable naming the process in which :class:`ElsewhereOnly` is refused."""


class ElsewhereOnly(ProposedController):
    """The proposed controller, refusing to be built in the process whose pid the environment's
    :data:`PARENT_PID` holds: a run of it completes only in another process."""

    name = "elsewhere_only"

    def __init__(self, options: ProposedGains, setup: ControllerSetup) -> None:
        if os.environ.get(PARENT_PID) == str(os.getpid()):
            raise ValueError("built in the process that asked for the run")
        super().__init__(options, setup)


class UndeclaredOutput(ProposedController):
    """Declares a diagnostic its output does not carry."""

    name = "undeclared_output"
    diagnostics = (*ProposedController.diagnostics, ("i_psi", "rad s", "never set"))


class StepWithoutState(ProposedController):
    """A step that takes the time only."""

    name = "step_without_state"

    def step(self, t: float) -> GuidanceOutput:  # type: ignore[override]
        raise AssertionError("never called: the contract check refuses the class first")


class ResetWithoutTarget(ProposedController):
    """A reset that cannot take the virtual target's start w0."""

    name = "reset_without_target"

    def reset(self, t0: float, state: State) -> None:  # type: ignore[override]
        raise AssertionError("never called: the contract check refuses the class first")


class _SetAtTick100(_Counting):
    """Sets its output's ``field`` to ``value`` at tick 100, the rest of the output as ever."""

    field = ""
    value = 0.0

    def step(self, t: float, state: State) -> GuidanceOutput:
        out = super().step(t, state)
        if self.ticks == FAULT_TICK + 1:
            setattr(out, self.field, self.value)
        return out


class NaNDemandAtTick100(_SetAtTick100):
    """Demands a NaN yaw moment at tick 100 while its applied one stays finite."""

    name = "nan_demand_at_100"
    field, value = "tau_r_cmd", float("nan")


class NaNGuidanceAtTick100(_SetAtTick100):
    """Reports a NaN cross-track error at tick 100, its inputs finite."""

    name = "nan_guidance_at_100"
    field, value = "y_e", float("nan")


class InfiniteDiagnosticAtTick100(_SetAtTick100):
    """Reports an infinite declared diagnostic (an ESO estimate) at tick 100."""

    name = "inf_diagnostic_at_100"
    field, value = "d_r_hat", float("inf")


class ReturnsNoneAtTick100(_Counting):
    """Returns None instead of its output at tick 100."""

    name = "returns_none_at_100"

    def step(self, t: float, state: State) -> GuidanceOutput:
        out = super().step(t, state)
        return None if self.ticks == FAULT_TICK + 1 else out  # type: ignore[return-value]


class HugeDiagnostics(ProposedController):
    """Finite diagnostics whose sum overflows (two ESO estimates of 1.5e308): not a fault."""

    name = "huge_diagnostics"

    def step(self, t: float, state: State) -> GuidanceOutput:
        out = super().step(t, state)
        out.d_u_hat = out.d_v_hat = 1.5e308  # type: ignore[attr-defined]
        return out
