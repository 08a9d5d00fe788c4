#!/usr/bin/python3
"""Algorithms 1, 2 and 3 side by side on one scenario (paper Figs. 10-12), from their run files.

Give the usvdmpc.run/2 files of the same scenario run with the algorithms to compare (any
order; each file's scenario.algorithm says which it is). Writes algorithms_<scenario>.png:
left, each algorithm's trajectories in the plane, one panel per algorithm; right, the formation
error of all of them against step, and the cross-track slot error of the vessels that receive
corrupted messages, with the fault windows shaded and Algorithm 1's link declarations marked.

The paper's names: Algorithm 1 = dmpc_pv (DMPC with post-verification), Algorithm 2 =
decentralized, Algorithm 3 = dmpc_no_pv (the DMPC of the paper's reference [40]).
"""

import math
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ beside the scripts
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import usvdmpc_io as io  # noqa: E402

import numpy as np  # noqa: E402

ALGORITHM_STYLE = {
    "dmpc_pv": dict(color="#1f77b4", linestyle="-", marker="o"),
    "decentralized": dict(color="#ff7f0e", linestyle="--", marker="s"),
    "dmpc_no_pv": dict(color="#2ca02c", linestyle="-.", marker="^"),
}


def _order(runs):
    def key(run):
        name = run["scenario"].get("algorithm")
        return io.ALGORITHM_ORDER.index(name) if name in io.ALGORITHM_ORDER else len(io.ALGORITHM_ORDER)
    return sorted(runs, key=key)


def _outcome(run):
    m = run.get("metrics") or {}
    parts = ["success" if m.get("success") else "failure"]
    if m.get("false_alarms"):
        parts.append(f"{m['false_alarms']} false alarms")
    late = sum(1 for f in m.get("faults") or [] if f.get("detected_late"))
    if late:
        parts.append(f"{late} fault{'s' if late > 1 else ''} seen only late")
    if m.get("isolated_vessels"):
        parts.append(f"{m['isolated_vessels']} isolated")
    rec = [f.get("recovery_steps") for f in m.get("faults") or []]
    if rec:
        parts.append("recovery " + "/".join(io.fmt(r) for r in rec) + " steps")
    peaks = [f.get("peak_formation_error") for f in m.get("faults") or []]
    if peaks:
        parts.append("peak E in fault windows " + "/".join(io.fmt(p, 2) for p in peaks) + f" {io.unit()}")
    return ", ".join(parts)


def plot_compare(runs, out_dir, name=None, marker_every=14):
    plt = io.pyplot()
    runs = _order(runs)
    scenario = runs[0]["scenario"].get("name", "scenario")
    names = [r["scenario"].get("algorithm") for r in runs]
    if len(set(names)) != len(names):
        raise io.InputError(f"{', '.join(r['_path'] for r in runs)}: two files with the same "
                            f"algorithm ({', '.join(map(str, names))}); give one run per algorithm")
    for r in runs[1:]:
        if r["scenario"].get("name") != scenario or io.steps_of(r) != io.steps_of(runs[0]):
            io.warn(f"{r['_path']}: scenario {r['scenario'].get('name')!r} with {io.steps_of(r)} steps "
                    f"differs from {runs[0]['_path']} ({scenario!r}, {io.steps_of(runs[0])} steps)")
    name = name or f"algorithms_{io.safe_name(scenario)}.png"
    n = len(runs)
    fig = plt.figure(figsize=(15, 3.0 * max(n, 2) + 1.2))
    gs = fig.add_gridspec(n, 2, width_ratios=[1.35, 1.0], hspace=0.42, wspace=0.16)
    ids = [v["id"] for v in runs[0]["vessels"]]
    colors = io.vessel_colors(len(ids))

    # Left: trajectories, one panel per algorithm, shared axes.
    first = None
    for row, run in enumerate(runs):
        ax = fig.add_subplot(gs[row, 0], sharex=first, sharey=first)
        first = first or ax
        steps = io.steps_of(run)
        poses = np.stack([io.vessel_array(v, "pose", 3, steps) for v in run["vessels"]], axis=1)
        centres, _, _ = io.reference_frame(run)
        io_receivers = {}
        for i, fault, start, end in io.fault_windows(run):
            for r in io.faulty_receivers(fault, run):
                io_receivers.setdefault(r, []).append((start, end))
        ax.plot(centres[:, 0], centres[:, 1], color="black", linestyle=":", linewidth=0.9)
        marks = list(range(0, steps, marker_every)) if marker_every > 0 else []
        for k, vid in enumerate(ids[:poses.shape[1]]):
            ax.plot(poses[:, k, 0], poses[:, k, 1], color=colors[k], linewidth=1.2,
                    label=io.vessel_name(vid) if row == 0 else None)
            ax.scatter(poses[marks, k, 0], poses[marks, k, 1], color=colors[k], s=14, zorder=4,
                       edgecolor="black", linewidth=0.3)
            for start, end in io_receivers.get(vid, []):
                seg = poses[max(start, 0):min(end + 1, steps), k, :2]
                ax.plot(seg[:, 0], seg[:, 1], color=io.FAULT_COLOR, linewidth=5, alpha=0.25,
                        solid_capstyle="round", zorder=2)
        for e in run.get("events") or []:
            if e["type"] == "link_declared_failed" and e.get("receiver") in ids and 0 <= e["step"] < steps:
                k = ids.index(e["receiver"])
                ax.scatter([poses[e["step"], k, 0]], [poses[e["step"], k, 1]], marker="x", s=50,
                           color=io.FAULT_COLOR, linewidth=2, zorder=5)
        algo = run["scenario"].get("algorithm")
        ax.set_title(f"{io.algorithm_label(algo)}: {_outcome(run)}", fontsize=10,
                     color=ALGORITHM_STYLE.get(algo, {}).get("color", "black"))
        ax.set_ylabel(f"y ({io.unit()})")
        if row == n - 1:
            ax.set_xlabel(f"x ({io.unit()})")
        else:
            ax.tick_params(labelbottom=False)
    handles, labels = first.get_legend_handles_labels()
    handles += [plt.Line2D([], [], color="black", linestyle=":"),
                plt.Line2D([], [], color=io.FAULT_COLOR, linewidth=5, alpha=0.25),
                plt.Line2D([], [], color=io.FAULT_COLOR, marker="x", linestyle="none", markersize=7,
                           markeredgewidth=2)]
    labels += ["reference path", "receiver during a fault", "link declared failed"]
    first.legend(handles, labels, loc="lower left", bbox_to_anchor=(0.0, 1.12), ncol=5, fontsize=7.5,
                 borderaxespad=0)

    # Right top: formation error of every algorithm.
    right = gs[:, 1].subgridspec(2, 1, hspace=0.28)
    ax = fig.add_subplot(right[0])
    io.shade_faults(ax, runs[0])
    for run in runs:
        algo = run["scenario"].get("algorithm")
        style = ALGORITHM_STYLE.get(algo, dict(color="0.3", linestyle="-", marker="."))
        fe = np.array([io.num(x) for x in run["formation_error"]])
        ax.plot(np.arange(len(fe)), fe, linewidth=1.6, markersize=3, label=io.algorithm_label(algo), **style)
    tol = io.num(io.dig(runs[0], "scenario", "success", "tolerance"))
    if math.isfinite(tol):
        ax.axhline(tol, color="0.4", linestyle=":", linewidth=1.0, label=f"tolerance {io.fmt(tol)} {io.unit()}")
    pv = [r for r in runs if r["scenario"].get("algorithm") == "dmpc_pv"]
    if pv:
        io.mark_events(ax, pv[0], annotate=True)
    ax.set_xlabel("step t")
    ax.set_ylabel(f"formation error E ({io.unit()})")
    ax.set_title("Formation error E(t) = maxᵢ ‖pᵢ − pᵢ*‖")
    ax.set_xlim(-0.5, io.steps_of(runs[0]) - 0.5)
    top = max((np.nanmax([io.num(x) for x in r["formation_error"]]) for r in runs), default=1.0)
    if math.isfinite(top) and top > 0:
        ax.set_ylim(-0.04 * top, 1.45 * top)
    ax.legend(loc="best", fontsize=7.5, ncol=2)

    # Right bottom: cross-track slot error of the receivers of corrupted messages.
    receivers = sorted({r for _, f, _, _ in io.fault_windows(runs[0]) for r in io.faulty_receivers(f, runs[0])})
    ax2 = fig.add_subplot(right[1], sharex=ax)
    io.shade_faults(ax2, runs[0], label=False)
    shown = receivers or ids
    dash = ["-", "--", "-.", ":"]
    for run in runs:
        algo = run["scenario"].get("algorithm")
        color = ALGORITHM_STYLE.get(algo, {}).get("color", "0.3")
        steps = io.steps_of(run)
        poses = np.stack([io.vessel_array(v, "pose", 3, steps) for v in run["vessels"]], axis=1)
        desired = io.desired_positions(run)
        theta = float(run["scenario"]["reference"]["heading"])
        e_cross = np.array([-math.sin(theta), math.cos(theta)])
        err = (poses[:, :, :2] - desired) @ e_cross
        for j, vid in enumerate(shown):
            if vid in ids:
                ax2.plot(np.arange(steps), err[:, ids.index(vid)], color=color,
                         linestyle=dash[j % len(dash)], linewidth=1.3,
                         label=f"{io.ALGORITHMS.get(algo, (algo,))[0]}, USV {vid}")
    ax2.axhline(0, color="black", linewidth=0.6)
    ax2.set_xlabel("step t")
    ax2.set_ylabel("cross-track slot error (L, left +)")
    ax2.set_title("Cross-track slot error of " + (
        "the receivers of corrupted messages (USV " + ", ".join(map(str, receivers)) + ")"
        if receivers else "every vessel"))
    ax2.legend(loc="upper right", fontsize=7, ncol=2 if len(shown) * n > 6 else 1)
    fig.suptitle(f"Algorithms compared on {scenario}: trajectories and formation error")
    path = io.save(fig, out_dir, name)
    labels = ", ".join(io.algorithm_label(r["scenario"].get("algorithm")) for r in runs)
    return io.Figure(path, f"Algorithms compared — {scenario}",
                     f"{labels} on the same scenario. Left: each algorithm's trajectories (dots every "
                     f"{marker_every} steps; thick red where a vessel receives corrupted messages; × where "
                     f"post-verification declared a link failed). Right: the formation error of each "
                     f"algorithm against step, and the cross-track slot error of the vessels whose "
                     f"incoming link is faulty; fault windows shaded.")


def main():
    parser = io.make_parser(__doc__.split("\n")[0], __doc__.split("\n", 1)[1])
    parser.add_argument("runs", nargs="+", metavar="RUN.json",
                        help="usvdmpc.run/2 files of one scenario, one per algorithm (2 or 3)")
    parser.add_argument("--out-dir", required=True, help="directory for the PNG (created)")
    parser.add_argument("--name", help="file name instead of algorithms_<scenario>.png")
    parser.add_argument("--marker-every", type=int, default=14, metavar="STEPS",
                        help="trajectory markers every STEPS steps (default 14)")
    args = parser.parse_args()
    if len(args.runs) < 2:
        parser.error("give at least two RUN.json files (one per algorithm)")
    if args.name and not args.name.startswith("algorithms"):
        parser.error("--name must start with 'algorithms'")
    runs = [io.load_run(p) for p in args.runs]
    io.ensure_dir(args.out_dir)
    print(plot_compare(runs, args.out_dir, args.name, args.marker_every).path)
    return 0


if __name__ == "__main__":
    io.run_main(main)
