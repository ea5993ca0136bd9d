"""What the three path-following controllers share: the kinematic layer, the tick's sequence
and the saturation of the demanded inputs. A subclass provides the dynamic law."""

from __future__ import annotations

from typing import ClassVar

from controller.base import ModelTerms, clip
from controller.contract import ControllerSetup, Diagnostic
from controller.guidance import FILTER_DIAGNOSTICS, GuidanceOutput, KinematicLaw
from plant.params import State


class PathFollower:
    """A controller: kinematic law (Eq. 5, 8, 10) then the subclass's dynamic law ``_demand``.

    ``saturate`` says whether the plant receives the clipped demand (always for the proposed
    controller; for a baseline only when ``saturate_baselines`` is set). A subclass declares
    ``name``, ``Options`` (:mod:`controller.spec`) and, beyond the command filters' states,
    its own ``diagnostics`` with the ``output_class`` that carries them.
    """

    diagnostics: ClassVar[tuple[Diagnostic, ...]] = FILTER_DIAGNOSTICS
    output_class: ClassVar[type[GuidanceOutput]] = GuidanceOutput

    def __init__(self, kinematics: KinematicLaw, setup: ControllerSetup, saturate: bool) -> None:
        self.dt = setup.dt
        self.output = self.output_class()
        self.kinematics = kinematics
        self.model = ModelTerms(setup.params)
        self.limits = setup.limits
        self.saturate = saturate
        self._started = False

    def reset(self, t0: float, state: State, w0: float = 0.0) -> None:
        """Virtual target at ``w0`` [m], command filters at rest on this tick's commands, and
        the dynamic layer's own states (``_reset_dynamics``)."""
        self.kinematics.reset(state, w0, self.output)
        self._reset_dynamics(state)
        self._started = True

    def step(self, t: float, state: State) -> GuidanceOutput:
        """This tick's inputs from the measured ``state`` at time ``t`` [s]."""
        if not self._started:
            self.reset(t, state)
        out = self.output
        self.kinematics.update(state, out)
        tau_u_cmd, tau_r_cmd = self._demand(state, out)
        out.tau_u_cmd, out.tau_r_cmd = tau_u_cmd, tau_r_cmd
        if self.saturate:
            lim = self.limits
            out.tau_u = clip(tau_u_cmd, lim.tau_u_min, lim.tau_u_max)
            out.tau_r = clip(tau_r_cmd, lim.tau_r_min, lim.tau_r_max)
        else:
            out.tau_u, out.tau_r = tau_u_cmd, tau_r_cmd
        self._applied(out)
        return out

    def _reset_dynamics(self, state: State) -> None:
        """Initialise the dynamic layer's states (observers, compensators); none by default."""

    def _demand(self, state: State, out: GuidanceOutput) -> tuple[float, float]:
        """(tau_u [N], tau_r [N m]) the dynamic law demands, given this tick's guidance."""
        raise NotImplementedError

    def _applied(self, out: GuidanceOutput) -> None:
        """Called with ``out.tau_u``/``out.tau_r`` set to what the plant receives."""
