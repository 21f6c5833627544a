"""PNG figures (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def _plt():  # lazy: matplotlib costs ~0.3 s to import
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(plt: Any, fig: Any, path: Path) -> Path:
    """Lay out, write the PNG (its folder made), close."""
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def swing_curves(path: Path, curves: Sequence[tuple[str, np.ndarray, np.ndarray]], *,
                 title: str, ylabel: str = "rotor angle delta (deg)",
                 ylim: tuple[float, float] | None = None) -> Path:
    """Plot (label, t, y) curves against simulated time and save a PNG."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    for label, t, y in curves:
        ax.plot(t, y, label=label, lw=1.3)
    ax.set_xlabel("simulated time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    if ylim is not None:
        ax.set_ylim(*ylim)
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(plt, fig, path)


def xy_curves(path: Path, curves: Sequence[tuple[str, np.ndarray, np.ndarray]], *, title: str,
              xlabel: str, ylabel: str, hline: float | None = None,
              marker: str = "o") -> Path:
    """Generic x-y plot (CCT versus P0, CCT versus delay, phase planes)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=110)
    for label, x, y in curves:
        ax.plot(x, y, marker=marker, ms=3, lw=1.3, label=label)
    if hline is not None:
        ax.axhline(hline, color="k", lw=0.8, ls="--")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(plt, fig, path)


Curve = tuple[str, np.ndarray, np.ndarray]


def stacked_time(path: Path, title: str, panels: Sequence[tuple[str, Sequence[Curve]]], *,
                 ylim: tuple[float, float] | None = None) -> Path:
    """One panel per (ylabel, curves), sharing the simulated-time axis."""
    plt = _plt()
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.2 + 2.3 * len(panels)), dpi=110,
                             sharex=True, squeeze=False)
    for ax, (ylabel, curves) in zip(axes[:, 0], panels, strict=True):
        for label, t, y in curves:
            ax.plot(t, y, label=label, lw=1.2)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        if ylim is not None and len(panels) == 1:
            ax.set_ylim(*ylim)
    axes[-1, 0].set_xlabel("simulated time (s)")
    axes[0, 0].set_title(title)
    return _save(plt, fig, path)


def phase_plane(path: Path, title: str, curves: Sequence[Curve]) -> Path:
    """delta (deg) against omega (rad/s), the paper's Fig 14."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 5), dpi=110)
    for label, d, w in curves:
        ax.plot(d, w, lw=1.0, label=label)
        ax.plot(d[:1], w[:1], "o", ms=4, color=ax.lines[-1].get_color())
    ax.set_xlabel("power angle delta (deg)")
    ax.set_ylabel("omega (rad/s)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(plt, fig, path)


def frontier_map(path: Path, cert: dict, *, title: str) -> Path:
    """The stable fraction of each (x, y) cell, and the frontier through it."""
    plt = _plt()
    x, y = cert["x"], cert["y"]
    z = np.array(cert["stable_fraction"])
    fig, ax = plt.subplots(figsize=(7, 4.8), dpi=110)
    xs, ys = np.array(x["values"], float), np.array(y["values"], float)
    im = ax.pcolormesh(_edges(xs), _edges(ys), z, cmap="RdYlGn", vmin=0, vmax=1,
                       shading="flat")
    fig.colorbar(im, ax=ax, label="fraction of seeds stable")
    fx = [f["x_max"] for f in cert["frontier"]]
    pts = [(a, b) for a, b in zip(fx, ys, strict=True) if a is not None]
    if pts:
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "k-o", ms=4, lw=1.5,
                label="frontier (largest x, all cells up to it stable)")
        ax.legend(loc="upper right", fontsize=8)
    ax.set_xlabel(x["key"])
    ax.set_ylabel(y["key"])
    ax.set_title(title)
    return _save(plt, fig, path)


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges around centres ``v`` (midpoints; half a step beyond the ends)."""
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def probability_plot(path: Path, summary: dict, *, title: str) -> Path:
    """P(stable) per clearing time with its Wilson 95 % interval."""
    plt = _plt()
    per = summary["by_clearing_time"]
    x = np.array([p["t_cl"] for p in per])
    y = np.array([p["p_stable"] for p in per], dtype=float)
    lo = np.array([p["wilson95"][0] for p in per])
    hi = np.array([p["wilson95"][1] for p in per])
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=110)
    ax.errorbar(x, y, yerr=[np.maximum(y - lo, 0), np.maximum(hi - y, 0)], fmt="o-",
                capsize=4, lw=1.3,
                label=f"P(stable), Wilson 95 % ({summary['runs']} runs each)")
    ax.set_ylim(-0.03, 1.03)
    ax.set_xlabel("clearing time t_cl (s)")
    ax.set_ylabel("probability of staying in synchronism")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(plt, fig, path)
