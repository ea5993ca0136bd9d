"""Sliding-mode baseline (after the paper's refs. [48, 49]), designed from the same model.

Surfaces: s_u = u - u_d and s_r = r - r_c, where r_c is the command-filtered
r_d = psi_d' - lambda_psi psi_e, i.e. s_r ~ (psi - psi_d)' + lambda_psi (psi - psi_d), the
classical first-order heading surface. Control: equivalent control from the model plus a
proportional reaching term and a boundary-layer switching term,
tau_u = m_u (-f_u - k_u s_u - eta_u sat(s_u / phi_u)),
tau_r = m_r (r_c' - f_r - k_r s_r - eta_r sat(s_r / phi_r)). No disturbance estimation."""

from __future__ import annotations

from typing import ClassVar

from controller.base import clip
from controller.contract import ControllerSetup
from controller.follower import PathFollower
from controller.guidance import GuidanceOutput, KinematicLaw
from controller.spec import SlidingModeGains
from plant.params import State


class SlidingModeController(PathFollower):
    """Boundary-layer SMC; the plant receives the demanded input unless
    ``setup.clip_inputs`` (``controller.saturate_baselines``; the paper ran the baselines
    unsaturated)."""

    name: ClassVar[str] = "sliding_mode"
    Options: ClassVar[type[SlidingModeGains]] = SlidingModeGains

    def __init__(self, options: SlidingModeGains, setup: ControllerSetup) -> None:
        g = options
        super().__init__(KinematicLaw(setup.path, g.k_x, g.lambda_psi, setup.lookahead_m,
                                      setup.u_d, g.filter_xi, g.filter_wn, setup.dt),
                         setup, setup.clip_inputs)
        self.k_u, self.k_r = g.k_u, g.k_r
        self.eta_u, self.eta_r = g.eta_u, g.eta_r
        self.inv_phi_u, self.inv_phi_r = 1.0 / g.phi_u, 1.0 / g.phi_r

    def _demand(self, state: State, out: GuidanceOutput) -> tuple[float, float]:
        u, v, r = state[3], state[4], state[5]
        m = self.model
        s_u = u - out.u_d
        s_r = r - out.r_c
        return (m.m_u * (-m.f_u(u, v, r) - self.k_u * s_u
                         - self.eta_u * clip(s_u * self.inv_phi_u, -1.0, 1.0)),
                m.m_r * (out.r_c_dot - m.f_r(u, v, r) - self.k_r * s_r
                         - self.eta_r * clip(s_r * self.inv_phi_r, -1.0, 1.0)))
