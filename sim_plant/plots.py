"""Plots of simulation runs (matplotlib, the ``plot`` extra): computing and showing apart.

Each function takes recorded columns (``t`` and signals as numpy arrays, the way
``plc_runtime.reports.scenario.ScenarioRun.columns()`` gives them) and writes a PNG. No engine,
no clock: only drawing.
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["PlotError", "plot_paper", "plot_pareto", "plot_spray"]

Columns = Mapping[str, np.ndarray]
STYLE = {"pid": ("PID (fuzzy adaptation off)", "#d62728", "-"),
         "fuzzy": ("fuzzy PID (paper's rules)", "#1f77b4", "-"),
         "vufuzzy": ("variable-universe fuzzy PID", "#2ca02c", "--")}


class PlotError(RuntimeError):
    """matplotlib is missing: install the ``plot`` extra."""


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - the test extra installs it
        raise PlotError("plots need matplotlib: pip install 'plc-runtime[plot]'") from exc
    return plt


def plot_paper(runs: Mapping[str, Columns], title: str, path: str | Path,
               windows: Sequence[tuple[float, float, str]]) -> None:
    """All controllers of one paper scenario on one axis per time window.

    ``runs``: controller -> columns (t, setpoint, pv, u); ``windows``: (t0, t1, subtitle)
    per panel (the steps of the run, each where its transient happens).
    """
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(windows), figsize=(6.4 * len(windows), 4.6), squeeze=False)
    for ax, (t0, t1, sub) in zip(axes[0], windows, strict=True):
        ref = next(iter(runs.values()))
        k = (ref["t"] >= t0) & (ref["t"] <= t1)
        ax.plot(ref["t"][k], ref["setpoint"][k], color="black", lw=1.0, ls=":",
                label="setpoint")
        for ctrl, cols in runs.items():
            label, colour, ls = STYLE.get(ctrl, (ctrl, None, "-"))
            k = (cols["t"] >= t0) & (cols["t"] <= t1)
            i = int(np.argmax(np.where(k, cols["pv"], -np.inf)))
            ax.plot(cols["t"][k], cols["pv"][k], color=colour, ls=ls, lw=1.6,
                    label=f"{label}: peak {cols['pv'][i]:.3f} at {cols['t'][i]:.4f} s")
            ax.plot([cols["t"][i]], [cols["pv"][i]], "o", color=colour, ms=4)
        ax.set_xlim(t0, t1)
        ax.set_xlabel("time t (s)")
        ax.set_ylabel("plant output y (flow, model units)")
        ax.set_title(sub, fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    fig.suptitle(textwrap.fill(title, 70 * len(windows)), fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _events(ax: Any, events: Sequence[tuple[float, str]], label: bool) -> None:
    for i, (t, text) in enumerate(events):
        ax.axvline(t, color="grey", lw=0.8, ls=":")
        if label:
            ax.annotate(text, (t, 0.97 - 0.1 * (i % 3)), xycoords=("data", "axes fraction"),
                        xytext=(3, 0), textcoords="offset points", fontsize=7, va="top",
                        ha="left", color="dimgrey",
                        bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none",
                              "alpha": 0.8})


def plot_spray(cols: Columns, title: str, path: str | Path,
               events: Sequence[tuple[float, str]] = (), rate_target: float | None = None,
               counted: np.ndarray | None = None) -> None:
    """Flow, pressure and pump speed of a spray-plant run; with ``rate_target`` (L/ha)
    also the application rate and the ground speed, ``counted`` marking (booleans per
    sample) the time the rate criterion counts."""
    plt = _pyplot()
    t = cols["t"]
    has_rate = "rate_true" in cols and rate_target is not None
    has_state = "pid_pressure_State" in cols
    n = 4 if has_rate or has_state else 3
    fig, axes = plt.subplots(n, 1, figsize=(9.0, 2.4 * n + 0.6), sharex=True)
    ax = axes[0]
    ax.plot(t, cols["setpoint"], color="black", ls=":", lw=1.2, label="flow target")
    if "flow_ref" in cols:
        ax.plot(t, cols["flow_ref"], color="grey", lw=0.9, ls="--",
                label="reference (target through the expected lag)")
    if "flow_pv" in cols:
        ax.plot(t, cols["flow_pv"], color="#1f77b4", lw=0.7, alpha=0.6,
                label="flowmeter reading")
    ax.plot(t, cols["pv"], color="#d62728", lw=1.4, label="true boom flow")
    ax.set_ylabel("flow (L/min)")
    ax.legend(loc="lower right", fontsize=7, ncol=2)
    ax = axes[1]
    if "pressure_sp" in cols:
        ax.plot(t, cols["pressure_sp"], color="black", ls=":", lw=1.2,
                label="pressure setpoint")
    if "pressure_true" in cols:
        ax.plot(t, cols["pressure_true"], color="#9467bd", lw=1.4, label="true pressure")
    ax.set_ylabel("pressure (bar)")
    ax.legend(loc="lower right", fontsize=7)
    ax = axes[2]
    ax.plot(t, cols["u"], color="#2ca02c", lw=1.0, label="pump speed command")
    if "pump_speed_actual" in cols:
        ax.plot(t, cols["pump_speed_actual"], color="#8c564b", lw=1.0, ls="--",
                label="actual pump speed")
    ax.set_ylabel("pump speed (%)")
    ax.set_ylim(-5, 105)
    ax.legend(loc="lower right", fontsize=7)
    if has_rate:
        assert rate_target is not None
        ax = axes[3]
        ax.fill_between(t, 0.95 * rate_target, 1.05 * rate_target, color="#2ca02c",
                        alpha=0.2, label="target +-5 %")
        if counted is not None:
            ax.fill_between(t, 0.0, 1.6 * rate_target, where=~counted, color="grey",
                            alpha=0.15, step="post", label="not counted (below min. speed)")
        ax.plot(t, cols["rate_true"], color="#d62728", lw=1.2, label="true application rate")
        ax.set_ylim(0.0, 1.6 * rate_target)
        ax.set_ylabel("rate (L/ha)")
        sp = ax.twinx()
        sp.plot(t, cols["robot_speed"], color="black", lw=0.9, ls="--", label="ground speed")
        sp.set_ylabel("speed (km/h)")
        sp.set_ylim(0.0, max(1.0, 1.3 * float(np.max(cols["robot_speed"]))))
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = sp.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, loc="lower center", fontsize=7, ncol=4)
    if has_state:
        ax = axes[3]
        top = 5.5
        if "spraying" in cols:
            ax.fill_between(t, 0, top, where=cols["spraying"] > 0.5, color="#2ca02c",
                            alpha=0.15, step="post", label="spraying (sections open)")
        if "alarm_pressure_sensor" in cols:
            ax.fill_between(t, 0, top, where=cols["alarm_pressure_sensor"] > 0.5,
                            color="#d62728", alpha=0.2, step="post",
                            label="alarm.pressure_sensor")
        ax.step(t, cols["pid_pressure_State"], where="post", color="black", lw=1.2,
                label="pressure PID State")
        ax.set_ylim(-0.3, top)
        ax.set_yticks([0, 3, 4, 5], ["0 inactive", "3 auto", "4 manual", "5 subst."])
        ax.set_ylabel("state")
        ax.legend(loc="center right", fontsize=7)
    for i, a in enumerate(axes):
        a.grid(True, alpha=0.3)
        _events(a, events, label=i == 0)
    axes[-1].set_xlabel("time t (s)")
    axes[-1].set_xlim(float(t[0]), float(t[-1]))
    fig.suptitle(textwrap.fill(title, 100), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_pareto(overshoot: np.ndarray, rise: np.ndarray, feasible: np.ndarray,
                front: np.ndarray, path: str | Path, title: str,
                marks: Mapping[str, tuple[float, float]], goal: float | None = None,
                rise_limit: float | None = None) -> None:
    """Overshoot (%) against rise time (s) of every evaluated candidate, the Pareto front
    (indices ``front``), the candidates meeting every count (``feasible``) and named
    points ``marks`` (label -> (rise, overshoot)), with the goal lines."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.2, 5.0))
    ok = np.isfinite(overshoot) & np.isfinite(rise)
    ax.scatter(rise[ok & ~feasible] * 1e3, overshoot[ok & ~feasible], s=2, c="#bbbbbb",
               label="candidates", rasterized=True)
    if feasible.any():
        ax.scatter(rise[feasible] * 1e3, overshoot[feasible], s=4, c="#1f77b4",
                   label="meeting every count")
    if front.size:
        ax.plot(rise[front] * 1e3, overshoot[front], "-o", ms=3, c="#ff7f0e",
                label="Pareto front (overshoot vs rise)")
    for (label, (r, o)), color in zip(marks.items(), ("#d62728", "#2ca02c", "#9467bd"),
                                      strict=False):
        ax.plot([r * 1e3], [o], "*", ms=14, c=color, label=label)
    if goal is not None:
        ax.axhline(goal, ls=":", c="k", lw=1)
    if rise_limit is not None:
        ax.axvline(rise_limit * 1e3, ls=":", c="k", lw=1)
    ax.set_xlabel("rise time 10-90 % (ms)")
    ax.set_ylabel("overshoot (% of the step)")
    finite = overshoot[ok]
    if finite.size:
        ax.set_ylim(0, min(float(np.percentile(finite, 95)) * 1.1 + 1, 60))
        ax.set_xlim(0, float(np.percentile(rise[ok], 95)) * 1e3 * 1.1)
    ax.set_title("\n".join(textwrap.wrap(title, 70)), fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
