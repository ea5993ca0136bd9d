"""LOS guidance + PID: a path follower in about 50 lines, as a hil controller plug-in.

Guidance is hil's LOS law with a virtual target (``controller.guidance.KinematicLaw``, Eq. 5
and 8, with k_psi = 0 so that its ``r_d`` is the LOS heading's rate psi_d'). Surge: drag
feed-forward from the believed model plus PI on u_d - u. Heading: PID on psi_e = psi - psi_d
(the D term on r - psi_d'). Both scaled by the believed inertia, clipped to the input limits,
integrators frozen while their input saturates (anti-windup).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from controller.base import clip
from controller.contract import ControllerSetup, Diagnostic
from controller.guidance import FILTER_DIAGNOSTICS, GuidanceOutput, KinematicLaw
from plant.params import State


def _gain(default: float, doc: str, unit: str) -> float:
    return field(default=default, metadata={"doc": doc, "unit": unit, "min": 0.0})


@dataclass(frozen=True)
class LosPidOptions:
    """Gains of the LOS + PID follower (per unit mass / inertia)."""

    k_x: float = _gain(1.0, "virtual-target gain on the along-track error", "1/s")
    kp_u: float = _gain(2.0, "surge proportional gain", "1/s")
    ki_u: float = _gain(0.5, "surge integral gain", "1/s^2")
    kp_psi: float = _gain(4.0, "heading proportional gain", "1/s^2")
    ki_psi: float = _gain(1.0, "heading integral gain", "1/s^3")
    kd_psi: float = _gain(4.0, "heading derivative gain", "1/s")


class PidOutput(GuidanceOutput):
    __slots__ = ("i_u", "i_psi")
    i_u: float
    i_psi: float


class LosPid:
    """LOS guidance with PI surge and PID heading control."""

    name = "los_pid"
    Options = LosPidOptions
    diagnostics = (*FILTER_DIAGNOSTICS, Diagnostic("i_u", "m", "integral of u_d - u"),
                   Diagnostic("i_psi", "rad s", "integral of psi_e"))

    def __init__(self, options: LosPidOptions, setup: ControllerSetup) -> None:
        self.o, self.s, p = options, setup, setup.params
        self.guidance = KinematicLaw(setup.path, options.k_x, 0.0, setup.lookahead_m,
                                     setup.u_d, 0.7, 70.0, setup.dt)
        self.m_u, self.m_r, self.p = p.m_u, p.m_r, p
        self.output = PidOutput()

    def reset(self, t0: float, state: State, w0: float = 0.0) -> None:
        self.guidance.reset(state, w0, self.output)
        self.output.i_u = self.output.i_psi = 0.0

    def step(self, t: float, state: State) -> PidOutput:
        o, out, lim, p = self.o, self.output, self.s.limits, self.p
        u, r = state[3], state[5]
        self.guidance.update(state, out)
        e_u = out.u_d - u
        drag = p.X_u * out.u_d + p.X_uu * out.u_d * abs(out.u_d)
        out.tau_u_cmd = drag + self.m_u * (o.kp_u * e_u + o.ki_u * out.i_u)
        out.tau_r_cmd = -self.m_r * (o.kp_psi * out.psi_e + o.ki_psi * out.i_psi
                                     + o.kd_psi * (r - out.r_d))
        out.tau_u = clip(out.tau_u_cmd, lim.tau_u_min, lim.tau_u_max)
        out.tau_r = clip(out.tau_r_cmd, lim.tau_r_min, lim.tau_r_max)
        if out.tau_u == out.tau_u_cmd:  # anti-windup: integrate only while unsaturated
            out.i_u += self.s.dt * e_u
        if out.tau_r == out.tau_r_cmd:
            out.i_psi += self.s.dt * out.psi_e
        return out
