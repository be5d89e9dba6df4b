"""report.html for a run directory: commanded-vs-followed plots, clearance, wrench, phases, lighting, the grasp picture."""
from __future__ import annotations

import html
import json
import time as _time
from pathlib import Path

import numpy as np

from twin.analysis import HOME_CONFIG, RunAnalysis, analyse_run
from twin.lighting import FACES
from twin.preview import plot_clearance
from twin.render import render_lab

REPORT = "report.html"
PLOT_DPI = 100  # assumed: screen resolution for the report's PNGs
PLOT_POINTS = 4000  # smooth signals (positions, joint angles) are drawn with at most this many points per line;
                    # assumed: more than a PNG's width shows; the wrench and the phases keep every sample


def _every(a: RunAnalysis) -> slice:
    return slice(None, None, max(1, len(a.time) // PLOT_POINTS))


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    """Lay out, write and close a figure; the path for the report."""
    fig.tight_layout()
    fig.savefig(path)
    _plt().close(fig)
    return path


def _mark_grasp(ax, a: RunAnalysis):
    ax.axvline(a.grasp_time, color="tab:green", lw=0.8, ls=":")


def plot_tcp(a: RunAnalysis, arm: str, path: Path) -> Path | None:
    """The facility paper's figure: commanded vs followed x, y, z of one arm's TCP over time (lab frame)."""
    lab = a.lab
    if lab is None or (arm not in lab.tcp_cmd and arm not in lab.tcp_followed):
        return None
    plt = _plt()
    ev = _every(a)
    fig, axs = plt.subplots(3, 1, figsize=(9, 6.5), dpi=PLOT_DPI, sharex=True)
    for i, ax in enumerate(axs):
        if arm in lab.tcp_cmd:
            ax.plot(a.time[ev], lab.tcp_cmd[arm][ev, i], color="tab:orange", lw=1.4, label="commanded")
        if arm in lab.tcp_followed:
            ax.plot(a.time[ev], lab.tcp_followed[arm][ev, i], color="tab:blue", lw=1.0, ls="--",
                    label=f"followed ({lab.tcp_followed_source[arm]})")
        ax.set_ylabel(f"{'xyz'[i]}_L (m)")
        ax.grid(alpha=0.3)
        _mark_grasp(ax, a)
    axs[0].legend(fontsize=8)
    axs[0].set_title(f"{arm.upper()} TCP position: commanded vs followed")
    axs[-1].set_xlabel("time (s)")
    return _save(fig, path)


def plot_space(a: RunAnalysis, path: Path) -> Path | None:
    sp = a.space
    if sp is None or (sp.get("p_H_E") is None and sp.get("p_H_G") is None):
        return None
    plt = _plt()
    ev = _every(a)
    fig, axs = plt.subplots(4, 1, figsize=(9, 7.5), dpi=PLOT_DPI, sharex=True)
    for i in range(3):
        for port, c, label in (("p_H_E", "tab:orange", "chaser TCP E"), ("p_H_G", "tab:blue", "target fixture G")):
            if sp.get(port) is not None:
                axs[i].plot(a.time[ev], sp.get(port)[ev, i], color=c, lw=1.2, label=label)
        axs[i].set_ylabel(f"{'xyz'[i]}_H (m)")
        axs[i].grid(alpha=0.3)
        _mark_grasp(axs[i], a)
    if sp.get("p_H_E") is not None and sp.get("p_H_G") is not None:
        axs[3].plot(a.time[ev], np.linalg.norm(sp.get("p_H_E")[ev] - sp.get("p_H_G")[ev], axis=1), color="k", lw=1.2)
    axs[3].set_ylabel("|G - E| (m)")
    axs[3].grid(alpha=0.3)
    axs[0].legend(fontsize=8)
    axs[0].set_title("simulated chaser TCP and target grasp fixture (Hill frame)")
    axs[-1].set_xlabel("time (s)")
    return _save(fig, path)


def plot_joints(a: RunAnalysis, path: Path) -> Path | None:
    if a.lab is None:
        return None
    plt = _plt()
    ev = _every(a)
    fig, axs = plt.subplots(3, 1, figsize=(9, 7.5), dpi=PLOT_DPI, sharex=True)
    for ax, sl, name in ((axs[0], slice(0, 1), "rail s (m)"), (axs[1], slice(1, 7), "UR5e q (rad)"),
                         (axs[2], slice(7, 13), "UR10 q (rad)")):
        for label, c, ls in (("commanded", a.lab.config_cmd, "-"), ("followed", a.lab.config_meas, "--")):
            if c is not None:
                for j in range(sl.stop - sl.start):
                    ax.plot(a.time[ev], c[ev, sl][:, j], ls=ls, lw=1.0, color=f"C{j}",
                            label=f"{label}" if j == 0 else None)
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        _mark_grasp(ax, a)
    axs[-1].set_xlabel("time (s)")
    return _save(fig, path)


def plot_wrench(a: RunAnalysis, path: Path) -> Path | None:
    if a.wrench is None:
        return None
    plt = _plt()
    fig, axs = plt.subplots(2, 1, figsize=(9, 5.5), dpi=PLOT_DPI, sharex=True)
    for i, n in enumerate(("Fx", "Fy", "Fz")):
        axs[0].plot(a.time, a.wrench[:, i], lw=1.0, label=n)
    for i, n in enumerate(("Mx", "My", "Mz")):
        axs[1].plot(a.time, a.wrench[:, 3 + i], lw=1.0, label=n)
    axs[0].set_ylabel("force (N)")
    axs[1].set_ylabel("torque (N m)")
    for ax in axs:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        _mark_grasp(ax, a)
    axs[0].set_title("contact wrench on the chaser end effector (frame H)")
    axs[-1].set_xlabel("time (s)")
    return _save(fig, path)


def plot_energy(a: RunAnalysis, path: Path) -> Path | None:
    """The HIL loop's passivity-observer balance (LabMapping): what the lab contact took in, what the simulation
    gave, their difference (the energy the loop created) and what the passivity controller took out."""
    cols = {}
    for port, label in (("energy_lab_in", "lab side: work into the contact"),
                        ("energy_sim_out", "simulation side: work against the wrench sent"),
                        ("energy_injected", "injected (lab - simulation)"),
                        ("energy_pc", "planned by the passivity controller (one step ahead)")):
        if a.run.find(port, "lab") is None:
            return None
        cols[label] = a.run.vector(port, 1, "lab")
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 3.5), dpi=PLOT_DPI)
    for (label, y), style in zip(cols.items(), ("-", "--", "-", ":")):
        ax.plot(a.time, 1e3 * y, lw=1.0, ls=style, label=label)
    ax.set_ylabel("energy (mJ)")
    ax.set_xlabel("time (s)")
    ax.set_title("passivity observer of the HIL contact loop")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _mark_grasp(ax, a)
    return _save(fig, path)


def plot_phase(a: RunAnalysis, path: Path) -> Path | None:
    if a.phase is None:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 2.8), dpi=PLOT_DPI)
    ax.step(a.time, a.phase, where="post", color="tab:purple")
    ax.set_ylabel("controller phase")
    ax.set_xlabel("time (s)")
    ax.grid(alpha=0.3)
    _mark_grasp(ax, a)
    return _save(fig, path)


def plot_lighting(a: RunAnalysis, path: Path) -> Path | None:
    if a.lab_light is None and a.space_light is None:
        return None
    plt = _plt()
    rows = (a.lab_light is not None) + (a.space_light is not None)
    fig, axs = plt.subplots(rows, 1, figsize=(9, 3.2 * rows), dpi=PLOT_DPI, sharex=True, squeeze=False)
    r = 0
    if a.lab_light is not None:
        L = a.lab_light
        ax = axs[r, 0]
        for f in range(6):
            ax.plot(L.time, np.where(L.lit[:, f], L.cos[:, f], np.nan), lw=1.2, label=f"face {FACES[f]} lit (cos)")
            if L.shadow[:, f].any():
                ax.plot(L.time, L.shadow[:, f], lw=1.0, ls=":", label=f"face {FACES[f]} shadowed fraction")
        if L.glare.any():
            ax.fill_between(L.time, 0, 1, where=L.glare, color="red", alpha=0.15, label="lamp glare in D415")
        ax.set_ylim(0, 1.05)
        ax.set_title("lab: lamp on the mock-up faces, UR5e shadow, D415 glare")
        ax.legend(fontsize=7, ncol=3)
        ax.grid(alpha=0.3)
        _mark_grasp(ax, a)
        r += 1
    if a.space_light is not None:
        ts, cos, sun, lit = a.space_light
        ax = axs[r, 0]
        for f in range(6):
            ax.plot(ts, np.where(lit[:, f], cos[:, f] * sun, np.nan), lw=1.2, label=f"face {FACES[f]}")
        ax.set_ylim(0, 1.05)
        ax.set_title("space: Sun on the target faces (cos x visible Sun fraction); +z carries the solar panel")
        ax.legend(fontsize=7, ncol=6)
        ax.grid(alpha=0.3)
        _mark_grasp(ax, a)
    axs[-1, 0].set_xlabel("time (s)")
    return _save(fig, path)


def _table(d: dict) -> str:
    rows = "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(json.dumps(v, default=str))}</td></tr>"
                   for k, v in d.items())
    return f"<table>{rows}</table>"


def write_report(a: RunAnalysis, directory: Path | None = None) -> Path:
    """Write report.html (and its PNGs) into the run directory and the twin's flags into summary.json."""
    d = Path(directory) if directory is not None else a.run.path
    d.mkdir(parents=True, exist_ok=True)
    figures = []
    for name, fn, caption in (
            ("tcp_ur5e.png", lambda p: plot_tcp(a, "ur5e", p), "UR5e (chaser) TCP: commanded vs followed"),
            ("tcp_ur10.png", lambda p: plot_tcp(a, "ur10", p), "UR10 (target) TCP: commanded vs followed"),
            ("space.png", lambda p: plot_space(a, p), "simulated chaser TCP and grasp fixture"),
            ("joints.png", lambda p: plot_joints(a, p), "rail and joint angles"),
            ("clearance.png", lambda p: plot_clearance(a.preview, p) if a.preview is not None else None,
             "collision preview: clearance over time"),
            ("wrench.png", lambda p: plot_wrench(a, p), "contact wrench"),
            ("energy.png", lambda p: plot_energy(a, p), "HIL loop energy balance (passivity observer)"),
            ("phases.png", lambda p: plot_phase(a, p), "controller phases"),
            ("lighting.png", lambda p: plot_lighting(a, p), "lighting")):
        out = fn(d / name)
        if out is not None:
            figures.append((name, caption))
    if a.lab is not None:
        cfg = a.lab.config_anim[a.grasp_index]
        title = f"lab at the grasp moment, t = {a.grasp_time:.3f} s ({a.grasp_rule})"
    else:
        cfg = HOME_CONFIG
        title = "lab at the home configuration (this run records no lab signals)"
    hl = None
    if a.preview is not None and a.preview.first_contact is not None:
        hl = (a.preview.first_contact.body_a, a.preview.first_contact.body_b)
    render_lab(a.kin, cfg, d / "scene_grasp.png", title, highlight=hl)
    figures.insert(0, ("scene_grasp.png", title))
    flags = a.flags()
    a.run.update_summary("twin", flags)
    summary = a.run.summary()
    head = "clear" if a.preview is not None and a.preview.clear else (
        "NOT clear" if a.preview is not None else "no collision preview")
    body = [f"<h1>Run {html.escape(a.run.name)}</h1>",
            f"<p>{len(a.time)} samples, t = {a.time[0]:.6g} .. {a.time[-1]:.6g} s. Collision preview: "
            f"<b>{html.escape(head)}</b>. Grasp moment t = {a.grasp_time:.6g} s ({html.escape(a.grasp_rule)}).</p>"]
    if a.preview is not None:
        body.append(f"<pre>{html.escape(a.preview.text())}</pre>")
    elif a.preview_note:
        body.append(f"<p>Collision preview skipped: {html.escape(a.preview_note)}.</p>")
    for n in a.notes:
        body.append(f"<p class='note'>{html.escape(n)}</p>")
    body.append("<h2>Twin flags (summary.json 'twin')</h2>" + _table(flags.get("lighting", {})))
    for name, caption in figures:
        body.append(f"<figure><img src='{name}' alt='{html.escape(caption)}'><figcaption>{html.escape(caption)}"
                    f"</figcaption></figure>")
    body.append("<h2>summary.json</h2>" + _table({k: v for k, v in summary.items() if k != "twin"}))
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>run report: " + html.escape(a.run.name) +
            "</title><style>body{font-family:sans-serif;max-width:1000px;margin:auto}img{max-width:100%}"
            "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 6px;text-align:left;"
            "font-size:13px}.note{color:#a60}</style></head><body>" + "\n".join(body) + "</body></html>\n")
    out = d / REPORT
    out.write_text(page)
    return out


def report(run_dir, scene_path=None) -> tuple[Path, RunAnalysis, float]:
    """`hils twin report RUN`: report.html in the run directory; returns its path, the analysis and the seconds."""
    t0 = _time.perf_counter()
    a = analyse_run(run_dir, scene_path)
    return write_report(a), a, _time.perf_counter() - t0

