"""Figures of a trade study (matplotlib, no screen needed), from its trade_summary.json:

    fom_<parameter>   the figure of merit against each swept parameter (one line per value of the other
                      parameter of a two-parameter grid); infeasible points marked on the bottom axis
    carpet            two-parameter grids: the figure of merit as a carpet, lines of constant value of each
                      parameter over a staggered abscissa
    sensitivity       the elasticity of the figure of merit to each swept parameter (least-squares plane)
"""
from __future__ import annotations

import os

import numpy as np

from mdo.study.plots import _save


def _label(p: dict) -> str:
    return f"{p['name']} ({p['units']})" if p["units"] else p["name"]


def plot_trade(d: str, study, summary: dict) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.transforms import blended_transform_factory

    os.makedirs(os.path.join(d, "figures"), exist_ok=True)
    fmt = study.outputs.figures
    f = summary["figure_of_merit"]
    ylab = f"{f['label']} ({f['units']})" if f["units"] else f["label"]
    pts = summary["points"]
    params = summary["parameters"]
    written: list[str] = []
    grid2 = summary["design"] == "grid" and len(params) == 2
    for k, p in enumerate(params):
        fig, ax = plt.subplots(figsize=(6.5, 4.2))
        bottom = blended_transform_factory(ax.transData, ax.transAxes)
        if grid2:
            other = params[1 - k]
            for j, v in enumerate(other["values"]):
                row = sorted((r for r in pts if r["values"][other["name"]] == v), key=lambda r: r["values"][p["name"]])
                x = [r["values"][p["name"]] for r in row]
                y = [np.nan if r["figure_of_merit"] is None else r["figure_of_merit"] for r in row]
                ax.plot(x, y, "o-", color=f"C{j % 10}", ms=4, label=f"{other['name']} = {v:.4g}")
        else:
            row = sorted(pts, key=lambda r: r["values"][p["name"]])
            x = [r["values"][p["name"]] for r in row]
            y = [np.nan if r["figure_of_merit"] is None else r["figure_of_merit"] for r in row]
            ax.plot(x, y, "o-" if summary["design"] == "grid" else "o", color="C0", ms=5, label="certified")
        bad = [r["values"][p["name"]] for r in pts if r["figure_of_merit"] is None]
        if bad:
            ax.plot(bad, [0.02] * len(bad), "x", color="C3", ms=8, transform=bottom, clip_on=False,
                    label="infeasible (reason in trade.csv)")
        ax.set_xlabel(_label(p))
        ax.set_ylabel(ylab)
        ax.set_title(f"{summary['study']['name']}: {f['label']} against {p['name']}", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        written += _save(fig, d, f"fom_{p['name']}", fmt)
        plt.close(fig)
    if grid2:
        written += _carpet(plt, d, summary, ylab, fmt)
    written += _sensitivity(plt, d, summary, fmt)
    return written


def _carpet(plt, d, summary, ylab, fmt):
    a, b = summary["parameters"]
    na, nb = len(a["values"]), len(b["values"])
    F = np.full((na, nb), np.nan)
    for r in summary["points"]:
        i = a["values"].index(r["values"][a["name"]])
        j = b["values"].index(r["values"][b["name"]])
        if r["figure_of_merit"] is not None:
            F[i, j] = r["figure_of_merit"]
    # the abscissa only staggers the lines (a carpet's x axis carries no scale): x = i + j * stagger
    stagger = 0.5
    X = np.arange(na)[:, None] + stagger * np.arange(nb)[None, :]
    fig, ax = plt.subplots(figsize=(7, 4.8))
    for i in range(na):
        ax.plot(X[i], F[i], "-", color="C0", lw=1.2)
        if np.isfinite(F[i]).any():
            j = int(np.flatnonzero(np.isfinite(F[i]))[-1])
            ax.annotate(f"{a['name']} = {a['values'][i]:.4g}", (X[i, j], F[i, j]), fontsize=7, color="C0",
                        xytext=(4, 0), textcoords="offset points")
    for j in range(nb):
        ax.plot(X[:, j], F[:, j], "-", color="C1", lw=1.2)
        if np.isfinite(F[:, j]).any():
            i = int(np.flatnonzero(np.isfinite(F[:, j]))[0])
            ax.annotate(f"{b['name']} = {b['values'][j]:.4g}", (X[i, j], F[i, j]), fontsize=7, color="C1",
                        xytext=(-4, -10), textcoords="offset points", ha="right")
    ax.plot(X[np.isfinite(F)], F[np.isfinite(F)], "o", color="k", ms=3)
    bad = ~np.isfinite(F)
    if bad.any():
        ax.plot(X[bad], np.full(bad.sum(), np.nanmin(F) if np.isfinite(F).any() else 0.0), "x", color="C3",
                label="infeasible")
        ax.legend(fontsize=8)
    ax.set_xticks([])
    ax.set_ylabel(ylab)
    ax.set_title(f"{summary['study']['name']}: carpet of {a['name']} x {b['name']}", fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    out = _save(fig, d, "carpet", fmt)
    plt.close(fig)
    return out


def _sensitivity(plt, d, summary, fmt):
    s = {k: v for k, v in summary["sensitivity"].items() if v is not None}
    if not s:
        return []
    fig, ax = plt.subplots(figsize=(1.6 + 1.2 * len(s), 3.8))
    names = list(s)
    vals = [s[n] for n in names]
    ax.bar(names, vals, color=["C0" if v >= 0 else "C3" for v in vals])
    for i, v in enumerate(vals):
        ax.annotate(f"{v:+.3g}", (i, v), ha="center", va="bottom" if v >= 0 else "top", fontsize=8)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_ylabel(f"elasticity of {summary['figure_of_merit']['label']}\n(dF/F) / (dx/x)")
    ax.set_title("sensitivity over the trade", fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    out = _save(fig, d, "sensitivity", fmt)
    plt.close(fig)
    return out
