"""LOS guidance (Eq. 5) and the kinematic law with the virtual path parameter (Eq. 8).

Shared by the three controllers: each tick it evaluates the path at the virtual target w, the
path-frame errors, the virtual-target speed w' (Eq. 8, first line), the LOS heading psi_d, the
sideslip command filter (Eq. 10 on beta), the virtual yaw rate r_d (Eq. 8, second line) and the
r_d command filter (Eq. 10 on r_d), and writes them into the controller's output.
"""

from __future__ import annotations

from math import atan, cos, hypot, pi, sin

from controller.base import ControlOutput
from controller.contract import Diagnostic
from controller.filters import CommandFilter
from plant.frames import path_errors
from plant.params import State
from plant.paths import Path

TWO_PI = 2.0 * pi

FILTER_DIAGNOSTICS = (
    Diagnostic("beta_c", "rad", "command-filter output for beta (Eq. 10)"),
    Diagnostic("beta_c_dot", "rad/s", "its derivative"),
    Diagnostic("r_c", "rad/s", "command-filter output for r_d"),
    Diagnostic("r_c_dot", "rad/s^2", "its derivative"),
)
"""The command filters' states, recorded by every controller built on :class:`KinematicLaw`."""


class GuidanceOutput(ControlOutput):
    """:class:`ControlOutput` plus the command filters' outputs of :data:`FILTER_DIAGNOSTICS`."""

    __slots__ = ("beta_c", "beta_c_dot", "r_c", "r_c_dot")
    beta_c: float
    beta_c_dot: float
    r_c: float
    r_c_dot: float


class KinematicLaw:
    """Virtual target, LOS heading and virtual yaw rate for a path, run every ``dt`` [s].

    ``k_x`` [1/s] drives the along-track error, ``k_psi`` [1/s] the heading error
    psi_e = psi - psi_d, ``lookahead`` [m] is Delta of Eq. (5), ``u_d`` [m/s] the desired surge.
    """

    def __init__(self, path: Path, k_x: float, k_psi: float, lookahead: float, u_d: float,
                 filter_xi: float, filter_wn: float, dt: float) -> None:
        self.path = path
        self.k_x = k_x
        self.k_psi = k_psi
        self.delta = lookahead
        self.u_d = u_d
        self.dt = dt
        self.beta_filter = CommandFilter(filter_xi, filter_wn, dt)
        self.r_filter = CommandFilter(filter_xi, filter_wn, dt)
        self.w = 0.0
        self._r_d_prev = 0.0
        self._psi_f_dot = 0.0
        self._y_e_dot = 0.0

    def reset(self, state: State, w0: float, out: GuidanceOutput) -> None:
        """Put the virtual target at ``w0`` and the filters at rest on this tick's commands."""
        self.w = w0
        self._evaluate(state, out)
        self.beta_filter.reset(out.beta)
        out.beta_c, out.beta_c_dot = out.beta, 0.0
        out.r_d = -self.k_psi * out.psi_e + self._psi_d_dot(out, 0.0)
        self.r_filter.reset(out.r_d)
        self._r_d_prev = out.r_d

    def update(self, state: State, out: GuidanceOutput) -> None:
        """Fill this tick's guidance fields of ``out`` and advance the virtual target."""
        self._evaluate(state, out)
        bf = self.beta_filter
        bf.update(out.beta)
        out.beta_c, out.beta_c_dot = bf.s1, bf.s2
        r_d = -self.k_psi * out.psi_e + self._psi_d_dot(out, bf.s2)
        out.r_d = r_d
        out.r_d_dot = (r_d - self._r_d_prev) / self.dt
        self._r_d_prev = r_d
        rf = self.r_filter
        rf.update(r_d)
        out.r_c, out.r_c_dot = rf.s1, rf.s2
        self.w += self.dt * out.w_dot

    def _evaluate(self, state: State, out: ControlOutput) -> None:
        """Path point, path-frame errors, w' (Eq. 8), psi_d (Eq. 5) and psi_e."""
        p = self.path.eval(self.w)
        x_e, y_e, e_psi, beta = path_errors(state, p)
        u, v = state[3], state[4]
        v_t = hypot(u, v)
        w_dot = (v_t * cos(e_psi + beta) + self.k_x * x_e) / p.speed
        psi_d = p.psi_F - beta - atan(y_e / self.delta)
        psi = state[2]
        psi_e = (psi - psi_d + pi) % TWO_PI - pi
        out.w, out.w_dot, out.x_F, out.y_F = self.w, w_dot, p.x, p.y
        out.psi_F, out.kappa, out.x_e, out.y_e = p.psi_F, p.kappa, x_e, y_e
        out.e_psi, out.beta, out.psi_e = e_psi, beta, psi_e
        out.psi_d = psi - psi_e  # the desired heading on the same branch as psi
        out.u_d = self.u_d
        # rates used by psi_d' (Eq. 4 corrected): psi_F' = kappa |dp/dw| w', y_e'
        psi_f_dot = p.kappa * p.speed * w_dot
        self._psi_f_dot = psi_f_dot
        self._y_e_dot = v_t * sin(e_psi + beta) - psi_f_dot * x_e

    def _psi_d_dot(self, out: ControlOutput, beta_dot: float) -> float:
        """psi_d' = psi_F' - beta' - Delta y_e' / (Delta^2 + y_e^2) [rad/s]."""
        d = self.delta
        return self._psi_f_dot - beta_dot - d * self._y_e_dot / (d * d + out.y_e * out.y_e)
