"""The paper's controller: LOS guidance + kinematic law (Eq. 5, 8), command filters (Eq. 10),
linear ESOs for d_u, d_v, d_r, the dynamic law (Eq. 11, with -k_u (u - u_d)) and auxiliary
saturation compensators; the applied inputs are always saturated."""

from __future__ import annotations

from typing import ClassVar

from controller.contract import ControllerSetup, Diagnostic
from controller.filters import LinearESO, SaturationCompensator
from controller.follower import PathFollower
from controller.guidance import FILTER_DIAGNOSTICS, GuidanceOutput, KinematicLaw
from controller.spec import ProposedGains
from plant.params import State

ESO_DIAGNOSTICS = (
    Diagnostic("d_u_hat", "m/s^2", "ESO estimate of d_u"),
    Diagnostic("d_v_hat", "m/s^2", "ESO estimate of d_v"),
    Diagnostic("d_r_hat", "rad/s^2", "ESO estimate of d_r"),
)
COMPENSATOR_DIAGNOSTICS = (
    Diagnostic("chi_u", "m/s", "surge auxiliary saturation compensator state"),
    Diagnostic("chi_r", "rad/s", "yaw auxiliary saturation compensator state"),
)


class ProposedOutput(GuidanceOutput):
    """The guidance output plus the ESO estimates and the compensator states."""

    __slots__ = ("d_u_hat", "d_v_hat", "d_r_hat", "chi_u", "chi_r")
    d_u_hat: float
    d_v_hat: float
    d_r_hat: float
    chi_u: float
    chi_r: float


class ProposedController(PathFollower):
    """The robust path-following controller of the paper (see docs/controller.md)."""

    name: ClassVar[str] = "proposed"
    Options: ClassVar[type[ProposedGains]] = ProposedGains
    diagnostics = ESO_DIAGNOSTICS + FILTER_DIAGNOSTICS + COMPENSATOR_DIAGNOSTICS
    output_class = ProposedOutput
    output: ProposedOutput

    def __init__(self, options: ProposedGains, setup: ControllerSetup) -> None:
        g, dt = options, setup.dt
        super().__init__(KinematicLaw(setup.path, g.k_x, g.k_psi, setup.lookahead_m, setup.u_d,
                                      g.filter_xi, g.filter_wn, dt),
                         setup, saturate=True)
        self.k_u, self.k_r = g.k_u, g.k_r
        self.eso_u = LinearESO(g.eso_w_u, dt)
        self.eso_v = LinearESO(g.eso_w_v, dt)
        self.eso_r = LinearESO(g.eso_w_r, dt)
        self.chi_u = SaturationCompensator(g.k_chi_u, g.gamma_u, dt)
        self.chi_r = SaturationCompensator(g.k_chi_r, g.gamma_r, dt)
        self._f = (0.0, 0.0, 0.0)
        self._tau_u = self._tau_r = 0.0
        self._excess_u = self._excess_r = 0.0
        self._fresh = True

    def _reset_dynamics(self, state: State) -> None:
        """ESOs on the measured velocities with zero disturbance estimates, compensators
        empty, no input applied yet."""
        u, v, r = state[3], state[4], state[5]
        m = self.model
        self.eso_u.reset(u, m.f_u(u, v, r))
        self.eso_v.reset(v, m.f_v(u, v, r))
        self.eso_r.reset(r, m.f_r(u, v, r))
        self.chi_u.reset()
        self.chi_r.reset()
        self._tau_u = self._tau_r = 0.0
        self._excess_u = self._excess_r = 0.0
        self._fresh = True

    def _demand(self, state: State, out: GuidanceOutput) -> tuple[float, float]:
        """Eq. (11) with the ESO estimates and compensator states of this tick."""
        u, v, r = state[3], state[4], state[5]
        m = self.model
        f_u, f_v, f_r = m.f_u(u, v, r), m.f_v(u, v, r), m.f_r(u, v, r)
        self._f = (f_u, f_v, f_r)
        if self._fresh:  # first tick after reset: no interval to advance over yet
            self._fresh = False
        else:  # observers over the last interval, with the input that acted over it
            self.eso_u.update(u, f_u + self._tau_u / m.m_u)
            self.eso_v.update(v, f_v)
            self.eso_r.update(r, f_r + self._tau_r / m.m_r)
            self.chi_u.update(self._excess_u)
            self.chi_r.update(self._excess_r)
        d_u, d_r = self.eso_u.d_hat, self.eso_r.d_hat
        chi_u, chi_r = self.chi_u.chi, self.chi_r.chi
        mine = self.output  # is out, with the ESO and compensator slots
        mine.d_u_hat, mine.d_v_hat, mine.d_r_hat = d_u, self.eso_v.d_hat, d_r
        mine.chi_u, mine.chi_r = chi_u, chi_r
        # Eq. (11), surge with -k_u (u - u_d) (errata), u_d' = 0
        return (m.m_u * (-self.k_u * (u - out.u_d) - f_u - d_u + self.k_u * chi_u),
                m.m_r * (out.r_c_dot - self.k_r * (r - out.r_c) - f_r - d_r + self.k_r * chi_r))

    def _applied(self, out: GuidanceOutput) -> None:
        """Remember the applied inputs and the saturation excess for the next interval."""
        m = self.model
        f_u, f_v, f_r = self._f
        tau_u, tau_r = out.tau_u, out.tau_r
        self._excess_u = (tau_u - out.tau_u_cmd) / m.m_u
        self._excess_r = (tau_r - out.tau_r_cmd) / m.m_r
        self._tau_u, self._tau_r = tau_u, tau_r
        self.eso_u.hold(f_u + tau_u / m.m_u)
        self.eso_v.hold(f_v)
        self.eso_r.hold(f_r + tau_r / m.m_r)
