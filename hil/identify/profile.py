"""What ``hil identify`` writes: the profile file (:mod:`drivers.profile` reads it) and the
figure of measured against modelled feedback with the residuals."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from matplotlib.figure import Figure

from drivers.profile import FORMAT
from hil.identify.fit import Fit, Recording


def profile_data(fit: Fit, model: str, device: str, source: str,
                 emulator_config: Mapping[str, Any]) -> dict[str, Any]:
    """The profile of ``fit`` for device model ``model``, as YAML-ready data."""
    kind = fit.kind
    return {
        "format": FORMAT, "model": model, "kind": kind.name, "device": device,
        "source": source,
        "emulator": {k: (round(v, 6) if isinstance(v, float) else v)
                     for k, v in kind.emulator(fit.values, emulator_config).items()},
        "parameters": {p.name: {"value": round(fit.values[p.name], 6),
                                "std": round(fit.std[p.name], 6), "unit": p.unit,
                                "fitted": p.fitted, "meaning": p.doc}
                       for p in kind.parameters},
        "fit": {"estimation_percent": round(fit.estimation_fit, 2),
                "validation_percent": round(fit.validation_fit, 2)},
    }


def write_profile(path: Path, data: Mapping[str, Any]) -> None:
    """Write the profile ``data`` as YAML at ``path``."""
    path.write_text(yaml.safe_dump(dict(data), sort_keys=False), encoding="utf-8")


def draw_fit(path: Path, rec: Recording, y_model: np.ndarray, split: int, label: str,
             unit: str) -> None:
    """Measured and modelled feedback over time, the residuals below, the validation part
    shaded; a PNG at ``path``."""
    fig = Figure(figsize=(9, 5.5))
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    t = rec.t_y - rec.t_y[0]
    top.step(rec.t_sp - rec.t_y[0], rec.sp, where="post", lw=0.8, color="0.6",
             label="setpoint")
    top.plot(t, rec.y, lw=1.2, label="measured")
    top.plot(t, y_model, lw=1.0, ls="--", label="model")
    bottom.plot(t, rec.y - y_model, lw=0.8, color="C3")
    for ax in (top, bottom):
        if split < len(t):
            ax.axvspan(t[split], t[-1], color="0.93", zorder=0)
        ax.grid(alpha=0.3)
    top.set_ylabel(f"{label} [{unit}]")
    top.legend(loc="upper right", fontsize=8)
    top.set_title("estimation | validation (shaded)", fontsize=9)
    bottom.set_ylabel(f"residual [{unit}]")
    bottom.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
