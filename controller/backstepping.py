"""Conventional backstepping baseline (after the paper's ref. [43]): the same LOS guidance,
kinematic law and command filters as the proposed controller, and the model-based dynamic law
without disturbance estimation or saturation compensation:
tau_u = m_u (-k_u (u - u_d) - f_u), tau_r = m_r (r_c' - k_r (r - r_c) - f_r)."""

from __future__ import annotations

from typing import ClassVar

from controller.contract import ControllerSetup
from controller.follower import PathFollower
from controller.guidance import GuidanceOutput, KinematicLaw
from controller.spec import BacksteppingGains
from plant.params import State


class BacksteppingController(PathFollower):
    """Backstepping without ESOs or compensators; the plant receives the demanded input unless
    ``setup.clip_inputs`` (``controller.saturate_baselines``; the paper ran the baselines
    unsaturated)."""

    name: ClassVar[str] = "backstepping"
    Options: ClassVar[type[BacksteppingGains]] = BacksteppingGains

    def __init__(self, options: BacksteppingGains, setup: ControllerSetup) -> None:
        g = options
        super().__init__(KinematicLaw(setup.path, g.k_x, g.k_psi, setup.lookahead_m, setup.u_d,
                                      g.filter_xi, g.filter_wn, setup.dt),
                         setup, setup.clip_inputs)
        self.k_u, self.k_r = g.k_u, g.k_r

    def _demand(self, state: State, out: GuidanceOutput) -> tuple[float, float]:
        u, v, r = state[3], state[4], state[5]
        m = self.model
        return (m.m_u * (-self.k_u * (u - out.u_d) - m.f_u(u, v, r)),
                m.m_r * (out.r_c_dot - self.k_r * (r - out.r_c) - m.f_r(u, v, r)))
