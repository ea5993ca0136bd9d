"""What a controller is built from: its name, rate, guidance settings, options and model error.

Plain frozen dataclasses whose field metadata (doc, unit, min/max/choices) lets a generic YAML
validator check a config; defaults are the paper's Section 5 values where the paper gives them.
The gains dataclasses are the shipped controllers' ``Options`` (:mod:`controller.contract`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from plant.params import VehicleParams
from plant.params import documented as _f

SHIPPED = ("proposed", "backstepping", "sliding_mode")
"""The controllers hil ships (registered in the ``hil.controllers`` entry-point group)."""


@dataclass(frozen=True)
class ProposedGains:
    """Gains of the paper's controller (Section 5): kinematic law, dynamic law, ESOs, command
    filters and auxiliary saturation compensators."""

    k_x: float = _f(10.0, "virtual-target gain on the along-track error x_e (Eq. 8)", "1/s",
                    min=0.0)
    k_psi: float = _f(5.0, "heading gain on psi_e = psi - psi_d (Eq. 8)", "1/s", min=0.0)
    k_u: float = _f(20.0, "surge tracking gain (Eq. 11)", "1/s", min=0.0)
    k_r: float = _f(40.0, "yaw-rate tracking gain (Eq. 11)", "1/s", min=0.0)
    k_chi_u: float = _f(20.0, "decay rate of the surge saturation compensator", "1/s", min=0.0)
    k_chi_r: float = _f(50.0, "decay rate of the yaw saturation compensator", "1/s", min=0.0)
    gamma_u: float = _f(0.2, "weight of the saturation excess in the surge compensator", "",
                        min=0.0)
    gamma_r: float = _f(0.2, "weight of the saturation excess in the yaw compensator", "",
                        min=0.0)
    eso_w_u: float = _f(10.0, "bandwidth w1 of the surge ESO", "rad/s", min=0.0)
    eso_w_v: float = _f(10.0, "bandwidth w2 of the sway ESO", "rad/s", min=0.0)
    eso_w_r: float = _f(10.0, "bandwidth w3 of the yaw ESO", "rad/s", min=0.0)
    filter_xi: float = _f(0.7, "damping ratio xi_n of the command filters (Eq. 10)", "", min=0.0)
    filter_wn: float = _f(70.0, "natural frequency w_n of the command filters (Eq. 10)", "rad/s",
                          min=0.0)


@dataclass(frozen=True)
class BacksteppingGains:
    """Conventional backstepping baseline: the same guidance and kinematic law, model-based
    dynamic law without disturbance estimation or saturation compensation."""

    k_x: float = _f(10.0, "virtual-target gain on x_e", "1/s", min=0.0)
    k_psi: float = _f(5.0, "heading gain on psi_e", "1/s", min=0.0)
    k_u: float = _f(20.0, "surge tracking gain", "1/s", min=0.0)
    k_r: float = _f(40.0, "yaw-rate tracking gain", "1/s", min=0.0)
    filter_xi: float = _f(0.7, "damping ratio of the command filters", "", min=0.0)
    filter_wn: float = _f(70.0, "natural frequency of the command filters", "rad/s", min=0.0)


@dataclass(frozen=True)
class SlidingModeGains:
    """Sliding-mode baseline: surfaces s_u = u - u_d and s_r = r - r_d (r_d = psi_d' -
    lambda_psi psi_e), equivalent control from the model plus a boundary-layer switching term."""

    k_x: float = _f(10.0, "virtual-target gain on x_e", "1/s", min=0.0)
    lambda_psi: float = _f(5.0, "slope of the heading sliding surface", "1/s", min=0.0)
    k_u: float = _f(20.0, "proportional reaching gain of the surge surface", "1/s", min=0.0)
    k_r: float = _f(40.0, "proportional reaching gain of the yaw surface", "1/s", min=0.0)
    eta_u: float = _f(0.5, "switching gain of the surge surface", "m/s^2", min=0.0)
    eta_r: float = _f(0.5, "switching gain of the yaw surface", "rad/s^2", min=0.0)
    phi_u: float = _f(0.05, "boundary-layer width of the surge surface", "m/s", min=1e-9)
    phi_r: float = _f(0.05, "boundary-layer width of the yaw surface", "rad/s", min=1e-9)
    filter_xi: float = _f(0.7, "damping ratio of the command filters", "", min=0.0)
    filter_wn: float = _f(70.0, "natural frequency of the command filters", "rad/s", min=0.0)


def _scale(doc: str) -> float:
    return _f(1.0, f"controller's model {doc} = true value times this", "", min=0.0, max=10.0)


@dataclass(frozen=True)
class ModelScale:
    """How wrong the controller's copy of the vehicle model is: one factor per parameter of
    :class:`plant.params.VehicleParams` (1 = exact; 0.8 / 1.2 = off by -20 % / +20 %)."""

    m: float = _scale("m")
    I_z: float = _scale("I_z")
    X_udot: float = _scale("X_udot")
    Y_vdot: float = _scale("Y_vdot")
    N_rdot: float = _scale("N_rdot")
    X_u: float = _scale("X_u")
    X_uu: float = _scale("X_uu")
    Y_v: float = _scale("Y_v")
    Y_vv: float = _scale("Y_vv")
    N_r: float = _scale("N_r")
    N_rr: float = _scale("N_rr")

    def apply(self, params: VehicleParams) -> VehicleParams:
        """The parameters the controller believes in: each true value times its factor."""
        return VehicleParams(**{f.name: getattr(params, f.name) * getattr(self, f.name)
                                for f in fields(VehicleParams)})

    @classmethod
    def uniform(cls, factor: float) -> ModelScale:
        """Every parameter off by the same factor."""
        return cls(**{f.name: factor for f in fields(cls)})


@dataclass(frozen=True)
class ControllerSpec:
    """Which controller runs, how fast, with which guidance settings and options.

    ``sections`` holds each controller's options section ``controller.<its name>`` as given
    (built into its ``Options``); a controller without one runs with its defaults."""

    name: str = field(default="proposed", metadata={
        "doc": "controller to run: a registered name (proposed, backstepping, sliding_mode, or "
               "one a package registers in the entry-point group hil.controllers) or an import "
               "path 'package.module:Class'", "unit": ""})
    rate_hz: float = _f(1000.0, "control rate (also the plant's RK4 step in simulation)", "Hz",
                        min=1.0, max=100000.0)
    u_d: float = _f(1.0, "desired surge velocity (constant)", "m/s", min=0.0)
    lookahead_m: float = _f(3.0, "LOS look-ahead distance Delta (Eq. 5)", "m", min=1e-3)
    saturate_baselines: bool = field(default=False, metadata={
        "doc": "clip the baselines' inputs to the limits (the paper ran them unsaturated)",
        "unit": ""})
    model_error: ModelScale = field(default_factory=ModelScale, metadata={
        "doc": "scale factors on the controller's copy of the vehicle parameters"})
    sections: Mapping[str, Any] = field(default_factory=dict, metadata={
        "doc": "options sections of controllers by name (controller.proposed: {...}), each "
               "validated by the Options its controller declares", "section_map": True})
