"""Figures of a results directory (matplotlib, no screen needed), in the layout of the paper's Figs. 2-5:

    trajectory   altitude against downrange and against time: first guess, NLP path points, refined, target,
                 phase boundaries (Fig. 2)
    speed        speed and flight-path angle against time (Fig. 3)
    mass         mass against time (Fig. 4)
    controls     each control against time with the NLP's control nodes and the segment boundaries (Fig. 5)
    convergence  AIDEA's best penalised fitness against evaluations, one line per run
    objectives   every run's and every cluster's refined objective, certified or not

The trajectory figures show the best certified solution. Which variables are altitude, speed, angle and mass
is the study's `outputs.plot` (defaults h, v, gamma, m); downrange needs `lat`/`lon` states and a radius.
"""
from __future__ import annotations

import logging
import os

import numpy as np

from mdo.study import results as R
from mdo.transcription.controls import cgl_nodes

_log = logging.getLogger(__name__)

STYLE = {"guess": dict(color="0.55", ls="--", lw=1.2, label="first guess"),
         "nlp": dict(color="C0", ls="none", marker="o", ms=3, label="NLP (path points)"),
         "refined": dict(color="C3", ls="-", lw=1.4, label="refined")}


def _load_histories(d: str, sid: str) -> dict:
    out = {}
    for kind in ("guess", "nlp", "refined"):
        p = os.path.join(d, "histories", f"{sid}_{kind}.csv")
        if os.path.exists(p):
            out[kind] = R.read_table_csv(p)
    return out


def _phase_bounds(h: dict) -> list[float]:
    ph = h["phase"]
    return [float(h["time"][i]) for i in range(1, len(ph)) if ph[i] != ph[i - 1]]


def _downrange(h: dict, radius: float | None):
    if radius is None or "lat" not in h or "lon" not in h:
        return None
    lat, lon = h["lat"], h["lon"]
    c = np.sin(lat[0]) * np.sin(lat) + np.cos(lat[0]) * np.cos(lat) * np.cos(lon - lon[0])
    return radius * np.arccos(np.clip(c, -1.0, 1.0))


def _save(fig, d: str, name: str, formats) -> list[str]:
    paths = []
    for ext in formats:
        p = os.path.join(d, "figures", f"{name}.{ext}")
        tmp = os.path.join(d, "figures", f".tmp-{name}.{ext}")
        fig.savefig(tmp, dpi=130, format=ext)
        os.replace(tmp, p)
        paths.append(p)
    return paths


def _series(ax, hs: dict, x: str, y: str, scale=1.0, xf=None):
    for kind in ("guess", "nlp", "refined"):
        h = hs.get(kind)
        if h is None or y not in h:
            continue
        xv = xf(h) if xf is not None else h[x]
        if xv is None:
            continue
        ax.plot(xv, h[y] * scale, **STYLE[kind])


def _marks(ax, hs, target=None, scale=1.0):
    h = hs.get("refined") or hs.get("nlp")
    if h is not None:
        for i, t in enumerate(_phase_bounds(h)):
            ax.axvline(t, color="0.3", lw=0.8, ls=":", label="phase boundary" if i == 0 else None)
    if target is not None:
        ax.axhline(target * scale, color="C2", lw=1.0, ls="-.", label="target")


def plot_results(d: str) -> list[str]:
    """Make every figure of results directory d; returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mdo.study.schema import load

    study = load(os.path.join(d, "study.yaml"))
    summary = R.read_json(os.path.join(d, "summary.json"))
    fmt = study.outputs.figures
    pv = study.outputs.plot
    written: list[str] = []
    last = list(study.phases.values())[-1]
    targets = {c.name: c.equals for c in last.boundary_constraints if c.loc == "final" and c.equals is not None}
    best = summary.get("best")
    if best:
        hs = _load_histories(d, best["id"])
        what = best["run"] if best["label"] == best["strategy"] else f"{best['run']}, {best['label']}"
        title = f"{study.name}: best certified solution ({what})"
        alt, spd, ang, mass = pv["altitude"], pv["speed"], pv["flight_path_angle"], pv["mass"]
        radius = pv.get("downrange_radius")
        dr = (lambda h: None if _downrange(h, radius) is None else _downrange(h, radius) * 1e-3)
        deg = 180 / np.pi
        # (figure, [(y variable, scale, unit label, x label, x of a history, target)])
        layout = [("trajectory", [(alt, 1e-3, "km", "downrange (km)", dr, None),
                                  (alt, 1e-3, "km", "time (s)", None, targets.get(alt))]),
                  ("speed", [(spd, 1.0, "m/s", "time (s)", None, targets.get(spd)),
                             (ang, deg, "deg", "time (s)", None, targets.get(ang))]),
                  ("mass", [(mass, 1e-3, "t", "time (s)", None, None)])]
        for name, panels in layout:
            fig, axs = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 4.2), squeeze=False)
            for ax, (y, scale, unit, xlabel, xf, target) in zip(axs[0], panels):
                _series(ax, hs, "time", y, scale, xf=xf)
                if xf is None:
                    _marks(ax, hs, target, scale)
                ax.set_xlabel(xlabel)
                ax.set_ylabel(f"{y} ({unit})")
                ax.grid(alpha=0.3)
            axs[0, -1].legend(fontsize=8)
            fig.suptitle(title, fontsize=10)
            fig.tight_layout()
            written += _save(fig, d, name, fmt)
            plt.close(fig)
        written += _controls_figure(plt, d, study, best, hs, title, fmt)
    else:
        _log.warning("no certified solution in %s: no trajectory figures", d)
    written += _convergence_figure(plt, d, summary, fmt)
    written += _objectives_figure(plt, d, summary, study, fmt)
    return written


def _controls_figure(plt, d, study, best, hs, title, fmt):
    sol = R.read_json(os.path.join(d, "solutions", f"{best['id']}.json"))
    names = [c for ph in study.phases.values() for c in [v.name for v in ph.controls]]
    names = list(dict.fromkeys(names))
    fig, axs = plt.subplots(len(names), 1, figsize=(9, 2.6 * len(names)), sharex=True, squeeze=False)
    for ax, name in zip(axs[:, 0], names):
        scale = 180 / np.pi if any(v.name == name and v.units == "rad" for ph in study.phases.values()
                                   for v in ph.controls) else 1.0
        _series(ax, hs, "time", name, scale)
        t0, first = 0.0, True
        for pn, ph in study.phases.items():
            p = sol["solution"]["phases"][pn]
            dts = np.asarray(p["t_duration"], dtype=float)
            starts = t0 + np.concatenate([[0.0], np.cumsum(dts)[:-1]])
            if name in p["controls"]:
                u = np.asarray(p["controls"][name], dtype=float)
                tn = starts[:, None] + cgl_nodes(u.shape[1])[None, :] * dts[:, None]
                ax.plot(tn.ravel(), u.ravel() * scale, "k^", ms=4, label="control nodes" if first else None)
                first = False
            for i, s in enumerate(starts[1:]):
                ax.axvline(s, color="0.75", lw=0.6)
            t0 += float(dts.sum())
            ax.axvline(t0, color="0.3", lw=0.8, ls=":")
        ax.set_ylabel(f"{name}" + (" (deg)" if scale != 1.0 else ""))
        ax.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=8)
    axs[-1, 0].set_xlabel("time (s); thin lines: segment boundaries, dotted: phase boundaries")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out = _save(fig, d, "controls", fmt)
    plt.close(fig)
    return out


def _convergence_figure(plt, d, summary, fmt):
    runs = [r for r in summary["runs"] if r["strategy"] == "aidea" and r.get("strategy_info")]
    if not runs:
        return []
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for r in runs:
        h = r["strategy_info"].get("history") or {}
        best = np.array([np.nan if b is None else b for b in h.get("best", [])], dtype=float)
        if best.size:
            ax.plot(h["nfev"], best, lw=1, drawstyle="steps-post", label=r["run"])
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_xlabel("model evaluations")
    ax.set_ylabel("best penalised fitness (driver units)")
    ax.set_title("AIDEA convergence", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    out = _save(fig, d, "aidea_convergence", fmt)
    plt.close(fig)
    return out


def _objectives_figure(plt, d, summary, study, fmt):
    runs = summary["runs"]
    if not runs:
        return []
    fig, ax = plt.subplots(figsize=(8, 4.2))
    xs, labels = [], []
    for i, r in enumerate(runs):
        for sol in r["solutions"]:
            v = sol.get("objective_refined")
            # an NLP that diverged has no meaningful objective (it can be off by orders of magnitude)
            if v is None or not sol.get("success"):
                continue
            ok = bool(sol.get("certified"))
            ax.plot(i, study.objective.reported(v), "o" if ok else "x", color="C0" if ok else "C3", ms=5)
        xs.append(i)
        labels.append(r["run"])
    ax.plot([], [], "o", color="C0", label="certified")
    ax.plot([], [], "x", color="C3", label="NLP converged, not certified")
    ax.set_xticks(xs)
    ax.set_xticklabels(labels, rotation=70, fontsize=7)
    ax.set_ylabel(f"{study.objective.label} ({study.objective.units or ''})")
    ax.set_title("refined objective of every first guess the NLP converged", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = _save(fig, d, "objectives", fmt)
    plt.close(fig)
    return out
