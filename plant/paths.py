"""Desired paths parameterised by w: position, first/second derivative, tangent and curvature.

Every path gives ``eval(w) -> PathPoint`` on plain floats (coefficients are precomputed at set-up).
``speed`` is |dp/dw| (the paper's u_d*), ``psi_F = atan2(dy, dx)`` (Eq. 3, corrected) and
``kappa`` the signed curvature (dx ddy - dy ddx) / speed^3, so that d(psi_F)/dw = kappa * speed.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass, field
from math import atan2, cos, hypot, sin
from typing import NamedTuple, Protocol

import numpy as np


class PathPoint(NamedTuple):
    """The path at one parameter value: position [m], derivatives w.r.t. w [m/m, 1/m],
    tangent angle psi_F [rad], signed curvature kappa [1/m], speed |dp/dw| [m/m]."""

    x: float
    y: float
    dx: float
    dy: float
    ddx: float
    ddy: float
    psi_F: float
    kappa: float
    speed: float


class Path(Protocol):
    """A desired path: evaluates its geometry at a path parameter w."""

    def eval(self, w: float) -> PathPoint:
        """The path point at parameter ``w``."""
        ...


@dataclass(frozen=True)
class SinusoidSpec:
    """x_F = x0 + w, y_F = y0 + amplitude_m * sin(w / length_m)."""

    amplitude_m: float = field(default=10.0, metadata={
        "doc": "amplitude A of the sinusoid", "unit": "m"})
    length_m: float = field(default=20.0, metadata={
        "doc": "length scale B: y = A sin(w / B) (wavelength 2 pi B)", "unit": "m", "min": 1e-3})
    x0: float = field(default=0.0, metadata={"doc": "x offset of the path", "unit": "m"})
    y0: float = field(default=0.0, metadata={"doc": "y offset of the path", "unit": "m"})


@dataclass(frozen=True)
class CircleSpec:
    """A circle of radius_m about (center_x, center_y), w = arc length from start_angle_rad."""

    radius_m: float = field(default=20.0, metadata={
        "doc": "circle radius", "unit": "m", "min": 1e-3})
    center_x: float = field(default=0.0, metadata={"doc": "centre x", "unit": "m"})
    center_y: float = field(default=0.0, metadata={"doc": "centre y", "unit": "m"})
    start_angle_rad: float = field(default=0.0, metadata={
        "doc": "polar angle of the point w = 0 seen from the centre", "unit": "rad"})
    direction: str = field(default="ccw", metadata={
        "doc": "travel direction", "unit": "", "choices": ("ccw", "cw")})


@dataclass(frozen=True)
class LineSpec:
    """A straight line through (x0, y0) with heading heading_rad, w = arc length."""

    x0: float = field(default=0.0, metadata={"doc": "point at w = 0, x", "unit": "m"})
    y0: float = field(default=0.0, metadata={"doc": "point at w = 0, y", "unit": "m"})
    heading_rad: float = field(default=0.0, metadata={
        "doc": "direction of travel along the line", "unit": "rad"})


@dataclass(frozen=True)
class WaypointsSpec:
    """A natural cubic spline through the points, w = cumulative chord length; beyond the ends
    the path continues straight along the end tangent (C2, since a natural spline ends with zero
    second derivative)."""

    points: tuple[tuple[float, float], ...] = field(
        default=((0.0, 0.0), (20.0, 10.0), (40.0, 0.0), (60.0, -10.0), (80.0, 0.0),
                 (100.0, 10.0), (120.0, 0.0), (140.0, -10.0), (160.0, 0.0), (180.0, 10.0),
                 (200.0, 0.0), (220.0, -10.0), (240.0, 0.0)),
        metadata={"doc": "waypoints (x, y), at least 3, distinct consecutive points",
                  "unit": "m", "min_items": 3})


PATH_TYPES = ("sinusoid", "circle", "line", "waypoints")


@dataclass(frozen=True)
class PathSpec:
    """Which desired path to follow, and the parameters of each type."""

    type: str = field(default="sinusoid", metadata={
        "doc": "path type", "unit": "", "choices": PATH_TYPES})
    sinusoid: SinusoidSpec = field(default_factory=SinusoidSpec, metadata={
        "doc": "parameters of the sinusoid (used when type = sinusoid)"})
    circle: CircleSpec = field(default_factory=CircleSpec, metadata={
        "doc": "parameters of the circle (used when type = circle)"})
    line: LineSpec = field(default_factory=LineSpec, metadata={
        "doc": "parameters of the straight line (used when type = line)"})
    waypoints: WaypointsSpec = field(default_factory=WaypointsSpec, metadata={
        "doc": "parameters of the waypoint spline (used when type = waypoints)"})


def _point(x: float, y: float, dx: float, dy: float, ddx: float, ddy: float) -> PathPoint:
    speed = hypot(dx, dy)
    return PathPoint(x, y, dx, dy, ddx, ddy, atan2(dy, dx),
                     (dx * ddy - dy * ddx) / (speed * speed * speed), speed)


class SinusoidPath:
    """x_F = x0 + w, y_F = y0 + A sin(w / B)."""

    def __init__(self, spec: SinusoidSpec) -> None:
        self.a = spec.amplitude_m
        self.inv_b = 1.0 / spec.length_m
        self.x0, self.y0 = spec.x0, spec.y0

    def eval(self, w: float) -> PathPoint:
        """The path point at parameter ``w`` [m]."""
        phase = w * self.inv_b
        s, c = sin(phase), cos(phase)
        return _point(self.x0 + w, self.y0 + self.a * s, 1.0, self.a * self.inv_b * c,
                      0.0, -self.a * self.inv_b * self.inv_b * s)


class CirclePath:
    """A circle traversed at unit speed (w = arc length) counter-clockwise or clockwise."""

    def __init__(self, spec: CircleSpec) -> None:
        self.radius = spec.radius_m
        self.cx, self.cy = spec.center_x, spec.center_y
        self.theta0 = spec.start_angle_rad
        self.sign = 1.0 if spec.direction == "ccw" else -1.0

    def eval(self, w: float) -> PathPoint:
        """The path point at arc length ``w`` [m]."""
        theta = self.theta0 + self.sign * w / self.radius
        c, s = cos(theta), sin(theta)
        k = 1.0 / self.radius
        return _point(self.cx + self.radius * c, self.cy + self.radius * s,
                      -self.sign * s, self.sign * c, -k * c, -k * s)


class LinePath:
    """A straight line traversed at unit speed (w = arc length)."""

    def __init__(self, spec: LineSpec) -> None:
        self.x0, self.y0 = spec.x0, spec.y0
        self.c, self.s = cos(spec.heading_rad), sin(spec.heading_rad)

    def eval(self, w: float) -> PathPoint:
        """The path point at arc length ``w`` [m]."""
        return _point(self.x0 + w * self.c, self.y0 + w * self.s, self.c, self.s, 0.0, 0.0)


class WaypointsPath:
    """A natural cubic spline through waypoints, w = cumulative chord length [m]; straight
    continuation along the end tangents outside [0, total chord]."""

    def __init__(self, spec: WaypointsSpec) -> None:
        # imported here: scipy.interpolate takes ~0.5 s to import, which every bench process
        # and every `hil` command would otherwise pay for paths that need no spline
        from scipy.interpolate import CubicSpline

        pts = np.asarray(spec.points, dtype=float)
        if pts.ndim != 2 or pts.shape[0] < 3 or pts.shape[1] != 2:
            raise ValueError("waypoints need at least 3 (x, y) points")
        chords = np.hypot(*np.diff(pts, axis=0).T)
        if np.any(chords <= 0.0):
            raise ValueError("consecutive waypoints must be distinct")
        knots = np.concatenate(([0.0], np.cumsum(chords)))
        spline = CubicSpline(knots, pts, bc_type="natural")
        # spline.c[:, i, j]: coefficients of (w - knot_i)^(3-k) for segment i, coordinate j
        self.knots: list[float] = knots.tolist()
        self.cx: list[tuple[float, float, float, float]] = [
            tuple(spline.c[:, i, 0].tolist()) for i in range(len(chords))]
        self.cy: list[tuple[float, float, float, float]] = [
            tuple(spline.c[:, i, 1].tolist()) for i in range(len(chords))]
        self.last = len(chords) - 1
        self.start = self._on_spline(0, 0.0)
        self.end = self._on_spline(self.last, self.knots[-1] - self.knots[-2])

    def _on_spline(self, i: int, h: float) -> PathPoint:
        a, b, c, d = self.cx[i]
        e, f, g, k = self.cy[i]
        return _point(((a * h + b) * h + c) * h + d, ((e * h + f) * h + g) * h + k,
                      (3.0 * a * h + 2.0 * b) * h + c, (3.0 * e * h + 2.0 * f) * h + g,
                      6.0 * a * h + 2.0 * b, 6.0 * e * h + 2.0 * f)

    def eval(self, w: float) -> PathPoint:
        """The path point at parameter ``w`` [m]."""
        if w < 0.0:
            p, h = self.start, w
        elif w > self.knots[-1]:
            p, h = self.end, w - self.knots[-1]
        else:
            i = min(bisect_right(self.knots, w) - 1, self.last)
            return self._on_spline(i, w - self.knots[i])
        return _point(p.x + h * p.dx, p.y + h * p.dy, p.dx, p.dy, 0.0, 0.0)


def build_path(spec: PathSpec) -> Path:
    """The path object described by ``spec``."""
    if spec.type == "sinusoid":
        return SinusoidPath(spec.sinusoid)
    if spec.type == "circle":
        return CirclePath(spec.circle)
    if spec.type == "line":
        return LinePath(spec.line)
    if spec.type == "waypoints":
        return WaypointsPath(spec.waypoints)
    raise ValueError(f"unknown path type {spec.type!r}; expected one of {PATH_TYPES}")
