"""Plots of a run over time (matplotlib, Agg backend, imported on first use): PNG files."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .load import Run

LEDGER_FIELDS = ("initial", "poured", "in_containers", "in_flight", "removed")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # files only, never a window
    import matplotlib.pyplot as plt

    return plt


def containers(run: Run, path: Path) -> Path | None:
    """Volume (mL) and level height (level_y, m) of every container over time."""
    s = run.series("/liquid/containers")
    if not len(s):
        return None
    plt = _pyplot()
    fig, (vol, lev) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    for name in s.names("containers"):
        vol.plot(s.t, s[f"containers.{name}.volume"] * 1e6, label=name)
        lev.plot(s.t, s[f"containers.{name}.level_y"], label=name)
    vol.set_ylabel("volume (mL)")
    lev.set_ylabel("level height (m)")
    lev.set_xlabel("time (s)")
    vol.legend()
    vol.set_title("containers")
    return _save(fig, path)


def ledger(run: Run, path: Path) -> Path | None:
    """The ledger's terms (mL) and its imbalance (m³) over time."""
    s = run.series("/liquid/ledger")
    if not len(s):
        return None
    plt = _pyplot()
    fig, (terms, imb) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    for field in LEDGER_FIELDS:
        terms.plot(s.t, s[field] * 1e6, label=field)
    imb.plot(s.t, s["imbalance"], color="k")
    terms.set_ylabel("volume (mL)")
    imb.set_ylabel("imbalance (m³)")
    imb.set_xlabel("time (s)")
    terms.legend()
    terms.set_title("volume ledger")
    return _save(fig, path)


def colour(run: Run, path: Path) -> Path | None:
    """Each container's average colour (RGB) over time, and its spread from the first colour."""
    s = run.series("/colour/summary")
    if not len(s):
        return None
    plt = _pyplot()
    fig, (rgb, spread) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    for i, name in enumerate(s.names("containers")):
        avg = s[f"containers.{name}.average"]
        for c, channel in enumerate("rgb"):  # the line colour is the channel; the style, the container
            rgb.plot(s.t, avg[:, c], color=channel, linestyle=("-", "--", ":", "-.")[i % 4], label=f"{name} {channel}")
        spread.plot(s.t, colour_spread(avg), label=name)
    rgb.set_ylabel("average colour")
    spread.set_ylabel("distance from initial colour")
    spread.set_xlabel("time (s)")
    rgb.legend(ncol=2, fontsize="small")
    spread.legend()
    rgb.set_title("colour")
    return _save(fig, path)


def colour_spread(average: np.ndarray) -> np.ndarray:
    """How far a container's average colour has moved from its first value (RGB distance)."""
    return np.linalg.norm(average[:, :3] - average[:1, :3], axis=1)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path
