#!/usr/bin/python3
"""The paper's figures from one `usvdmpc run` output (usvdmpc.run/2).

For each RUN.json it writes, into --out-dir (TAG = scenario name, algorithm, plant if dynamic):
  trajectory_TAG.png       trajectories in the plane, markers every 14 steps, the formation
                           drawn at those instants; below, the positions relative to the
                           leader's reference point (path frame) against the slots (Figs. 5, 10-12)
  formation_error_TAG.png  formation and shape error against step, fault windows shaded,
                           detections and backup switches marked; slot error per vessel in
                           along-track, cross-track and heading (Fig. 6)
  upper_input_TAG.png      upper-layer inputs u, v, r = u*(0|t) per vessel (Fig. 7)
  lower_output_TAG.png     the lower layer's velocity state u, v, r per vessel (lower_output[],
                           Fig. 8), the upper-layer command it tracks dotted
  lower_input_TAG.png      lower-layer inputs tau_u, tau_r per vessel (Fig. 9)
  residuals_TAG.png        post-verification residuals r_ij at each receiver against sigma
                           (only for runs with post-verification)
"""

import math
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ beside the scripts
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import usvdmpc_io as io  # noqa: E402

import numpy as np  # noqa: E402


def _title_tag(run):
    sc = run["scenario"]
    algo = io.algorithm_label(sc.get("algorithm", "?"))
    return f"{sc.get('name', 'run')}, {algo}, {sc.get('plant', 'kinematic')} plant"


def _path_frame(run, poses):
    """Along-track and cross-track positions of every vessel relative to the reference point."""
    centres, theta, _ = io.reference_frame(run)
    e_along = np.array([math.cos(theta), math.sin(theta)])
    e_cross = np.array([-math.sin(theta), math.cos(theta)])
    rel = poses[:, :, :2] - centres[:, None, :]
    return rel @ e_along, rel @ e_cross


def _poses(run):
    steps = io.steps_of(run)
    return np.stack([io.vessel_array(v, "pose", 3, steps) for v in run["vessels"]], axis=1)


def _check_reference(run, poses):
    """Warns when the formation error recomputed from the reference model disagrees with the
    file's: the path-frame panels assume the straight reference of SPEC D15."""
    desired = io.desired_positions(run)
    mine = np.nanmax(np.linalg.norm(poses[:, :, :2] - desired, axis=2), axis=1)
    theirs = np.array([io.num(x) for x in run["formation_error"]])
    ok = np.isfinite(mine) & np.isfinite(theirs)
    if ok.any() and np.max(np.abs(mine[ok] - theirs[ok])) > 1e-6 * max(1.0, np.max(theirs[ok])):
        io.warn(f"{run['_path']}: formation error recomputed from scenario.reference differs from "
                f"formation_error[] by {np.max(np.abs(mine[ok] - theirs[ok])):.3g} {io.unit()}; the path-frame "
                f"panels assume a straight constant-speed reference")


def _markers(steps, every):
    return list(range(0, steps, every)) if every > 0 else []


def plot_trajectory(run, out_dir, tag, marker_every=14):
    plt = io.pyplot()
    steps = io.steps_of(run)
    poses = _poses(run)
    _check_reference(run, poses)
    ids = [v["id"] for v in run["vessels"]]
    colors = io.vessel_colors(len(ids))
    instants = _markers(steps, marker_every)
    if steps - 1 not in instants:
        instants.append(steps - 1)
    centres, theta, rot = io.reference_frame(run)
    offsets = np.array(run["scenario"]["formation"]["offsets"], dtype=float)

    fig = plt.figure(figsize=(12, 8.4))
    gs = fig.add_gridspec(2, 2, height_ratios=[1.0, 1.2], width_ratios=[3.0, 1.0],
                          hspace=0.3, wspace=0.05)
    ax = fig.add_subplot(gs[0, 0])
    # Formation at the marker instants: the outline (convex hull) of the six positions.
    for t in instants:
        pts = poses[t, :, :2]
        if not np.all(np.isfinite(pts)):
            continue
        hull = np.array(io.convex_hull(pts))
        if len(hull) >= 3:
            ax.fill(hull[:, 0], hull[:, 1], color="0.5", alpha=0.12, zorder=1)
            ax.plot(np.r_[hull[:, 0], hull[0, 0]], np.r_[hull[:, 1], hull[0, 1]],
                    color="0.45", linewidth=0.8, linestyle="--", zorder=1)
        ax.annotate(f"t={t}", xy=(np.nanmean(pts[:, 0]), np.nanmax(pts[:, 1])), xytext=(0, 6),
                    textcoords="offset points", ha="center", fontsize=8, color="0.3")
    ax.plot(centres[:, 0], centres[:, 1], color="black", linestyle=":", linewidth=1.0,
            label="leader's reference path", zorder=2)
    receivers = {}
    for i, fault, start, end in io.fault_windows(run):
        for r in io.faulty_receivers(fault, run):
            receivers.setdefault(r, []).append((start, end, i))
    for k, vid in enumerate(ids):
        xy = poses[:, k, :2]
        ax.plot(xy[:, 0], xy[:, 1], color=colors[k], linewidth=1.4, label=io.vessel_label(vid, len(ids)), zorder=3)
        m = [t for t in instants if t < steps]
        ax.scatter(xy[m, 0], xy[m, 1], color=colors[k], s=22, zorder=4, edgecolor="black", linewidth=0.4)
        for start, end, i in receivers.get(vid, []):
            seg = xy[max(start, 0):min(end + 1, steps)]
            ax.plot(seg[:, 0], seg[:, 1], color=io.FAULT_COLOR, linewidth=5, alpha=0.25, zorder=2,
                    solid_capstyle="round")
    if receivers:
        ax.plot([], [], color=io.FAULT_COLOR, linewidth=5, alpha=0.25,
                label="receiver of corrupted messages\n(fault window)")
    for e in run.get("events") or []:
        if e["type"] == "link_declared_failed":
            k = ids.index(e["receiver"]) if e.get("receiver") in ids else None
            if k is not None and 0 <= e["step"] < steps:
                ax.scatter([poses[e["step"], k, 0]], [poses[e["step"], k, 1]], marker="x",
                           color=io.FAULT_COLOR, s=60, zorder=5, linewidth=2)
    if any(e["type"] == "link_declared_failed" for e in run.get("events") or []):
        ax.scatter([], [], marker="x", color=io.FAULT_COLOR, s=60, linewidth=2,
                   label="link declared failed (at receiver)")
    ax.set_xlabel(f"x ({io.unit()})")
    ax.set_ylabel(f"y ({io.unit()})")
    ax.set_title(f"Trajectories in the plane (markers every {marker_every} steps, formation outline "
                 f"at those instants; axes not to scale)")

    # Path frame: position relative to the leader's reference point, against each slot.
    ax2 = fig.add_subplot(gs[1, 0])
    along, cross = _path_frame(run, poses)
    for k, vid in enumerate(ids):
        ax2.plot(along[:, k], cross[:, k], color=colors[k], linewidth=1.2, zorder=3)
        ax2.scatter(along[0, k], cross[0, k], facecolor="white", edgecolor=colors[k], s=40, zorder=4,
                    linewidth=1.5)
        ax2.scatter(along[-1, k], cross[-1, k], color=colors[k], s=30, zorder=5)
        ax2.scatter(offsets[k, 0], offsets[k, 1], marker="s", facecolor="none", edgecolor="black",
                    s=110, linewidth=0.9, zorder=2)
        if len(ids) <= 2 * io.MANY_VESSELS or k % max(1, len(ids) // 12) == 0:
            ax2.annotate(str(vid), xy=(offsets[k, 0], offsets[k, 1]), xytext=(7, 5),
                         textcoords="offset points", fontsize=8)
    ax2.scatter([], [], marker="s", facecolor="none", edgecolor="black", s=60, label="formation slot")
    ax2.scatter([], [], facecolor="white", edgecolor="0.3", s=30, label="t = 0")
    ax2.scatter([], [], color="0.3", s=25, label=f"t = {steps - 1}")
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.set_xlabel(f"along-track position relative to the reference point ({io.unit()})")
    ax2.set_ylabel(f"cross-track ({io.unit()}, left +)")
    ax2.set_title("Path frame: convergence onto the slots")

    axt = fig.add_subplot(gs[:, 1])
    axt.axis("off")
    handles, labels = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    axt.legend(handles + h2, labels + l2, loc="upper left", fontsize=7.5, borderaxespad=0,
               bbox_to_anchor=(0.04, 1.0))
    axt.text(0.04, 0.5, _metrics_text(run), va="top", ha="left", family="monospace", fontsize=7.5,
             transform=axt.transAxes)
    # A large fleet: the vessels' colours as a bar beside the path-frame plot
    # (the side column's legend and metrics text grow with the faults).
    io.vessel_colorbar(fig, ax2, len(ids))
    fig.suptitle(f"Formation trajectories — {_title_tag(run)}")
    fig.subplots_adjust(left=0.06, right=0.99, top=0.91, bottom=0.07)
    path = io.save(fig, out_dir, f"trajectory_{tag}.png")
    caption = (f"Top: the {len(ids)} vessels' paths in the plane (axes not to scale) with the leader's "
               f"reference path dotted, dots every {marker_every} steps and the formation's outline "
               f"(convex hull of the positions) at those instants")
    if receivers:
        caption += "; thick red: a receiver's path while a fault corrupts its incoming messages"
    if any(e["type"] == "link_declared_failed" for e in run.get("events") or []):
        caption += "; ×: where post-verification declared a link failed"
    caption += (". Bottom: each vessel's position relative to the leader's reference point in the "
                "path frame, from its start (hollow) to the last step (filled), against its formation "
                "slot (square); the box on the right lists the run's metrics and events. ")
    caption += _facts(run)
    return io.Figure(path, f"Trajectories — {_title_tag(run)}", caption)


def _facts(run):
    """One or two sentences of what the run did, from its metrics and series."""
    m = run.get("metrics") or {}
    fe = [io.num(x) for x in run["formation_error"]]
    out = []
    conv = m.get("converged_step")
    if io.finite(conv):
        out.append(f"The formation converges (E within tolerance) at step {conv}")
    else:
        out.append("The formation never converges")
    if fe and math.isfinite(fe[-1]):
        out[-1] += f" and ends with E = {io.fmt(fe[-1])} {io.unit()}"
    out[-1] += "."
    faults = io.fault_windows(run)
    mf = m.get("faults") or []
    within = io.dig(run, "scenario", "success", "recover_within")
    within = int(within) if io.finite(within) else 0
    for i, fault, start, end in faults:
        if start >= len(fe):
            out.append(f"Fault {i} ({io.fault_short(fault)}) starts after the last step: not simulated.")
            continue
        window = [v for v in fe[max(start, 0):min(end + within, len(fe))] if math.isfinite(v)]
        f = mf[i] if i < len(mf) else {}
        text = f"Fault {i} ({io.fault_short(fault)}): "
        if f.get("detected") is True:
            text += f"detected after {io.fmt(f.get('detection_delay'))} steps, "
        elif f.get("detected_late") is True:
            text += (f"seen only {io.fmt(f.get('late_after_end'))} steps after it stopped (late, not a "
                     f"detection), ")
        elif f.get("detected") is False:
            text += "not detected, "
        if window:
            text += f"largest E in its window {io.fmt(max(window))} {io.unit()}, "
        rec = f.get("recovery_steps")
        text += (f"back in the band {io.fmt(rec)} steps after its start." if io.finite(rec)
                 else "never back in the band.")
        out.append(text)
    if io.finite(m.get("false_alarms")) and m["false_alarms"] > 0:
        out.append(f"{m['false_alarms']} false alarms.")
    ex = m.get("excursions") or []
    if ex:
        out.append(f"{len(ex)} excursion{'s' if len(ex) > 1 else ''} out of band after converging, the longest "
                   f"{io.fmt(m.get('longest_excursion'))} steps" + (", one still open at the end" if m.get("unrecovered") else "") + ".")
    if io.finite(m.get("isolated_vessels")) and m["isolated_vessels"] > 0:
        out.append(f"{m['isolated_vessels']} follower(s) isolated at the end (no healthy sender).")
    return " ".join(out)


def _metrics_text(run):
    sc = run["scenario"]
    m = run.get("metrics") or {}
    lines = [f"algorithm       {sc.get('algorithm')}",
             f"plant           {sc.get('plant', 'kinematic')}",
             f"steps           {io.steps_of(run)} × {io.fmt(run['dt'])} s",
             f"σ               {io.fmt(io.dig(sc, 'pv', 'sigma'))} {io.unit()}", "",
             f"converged step  {io.fmt(m.get('converged_step'))}",
             f"final E         {io.fmt(m.get('final_formation_error'))} {io.unit()}",
             f"peak E after it {io.fmt(m.get('peak_formation_error'))} {io.unit()}",
             f"RMS E           {io.fmt(m.get('rms_formation_error'))} {io.unit()}",
             f"excursions      {len(m.get('excursions') or [])}, longest {io.fmt(m.get('longest_excursion'))}"
             + (" (open)" if m.get("unrecovered") else ""),
             f"false alarms    {io.fmt(m.get('false_alarms'))}",
             f"isolated        {io.fmt(m.get('isolated_vessels'))}",
             f"success         {io.fmt(m.get('success'))}"]
    for i, f in enumerate(m.get("faults") or []):
        lines.append(f"fault {i}: detected {io.fmt(f.get('detected'))}, late {io.fmt(f.get('detected_late'))},")
        lines.append(f"  delay {io.fmt(f.get('detection_delay'))}, onset {io.fmt(f.get('onset'))}, "
                     f"recovery {io.fmt(f.get('recovery_steps'))},")
        lines.append(f"  out of band {io.fmt(f.get('out_of_band_steps'))} steps, peak E "
                     f"{io.fmt(f.get('peak_formation_error'), 2)} {io.unit()}")
    events = io.event_summary(run, short=True)
    if events:
        lines.append("")
        lines += events[:8]
        if len(events) > 8:
            lines.append(f"... {len(events) - 8} more events")
    return "\n".join(lines)


def plot_formation_error(run, out_dir, tag):
    plt = io.pyplot()
    steps = io.steps_of(run)
    t = np.arange(steps)
    fe = np.array([io.num(x) for x in run["formation_error"]])
    se = np.array([io.num(x) for x in run.get("shape_error") or [None] * steps])
    tol = io.num(io.dig(run, "scenario", "success", "tolerance"))
    poses = _poses(run)
    ids = [v["id"] for v in run["vessels"]]
    colors = io.vessel_colors(len(ids))

    fig = plt.figure(figsize=(11, 8))
    gs = fig.add_gridspec(2, 3, height_ratios=[1.25, 1.0], hspace=0.35, wspace=0.3)
    ax = fig.add_subplot(gs[0, :])
    floor = 1e-9
    ax.semilogy(t, np.maximum(fe, floor), color="black", linewidth=1.8, marker="o", markersize=2.5,
                label="formation error E(t) = maxᵢ ‖pᵢ − pᵢ*‖")
    if np.isfinite(se).any():
        ax.semilogy(t, np.maximum(se, floor), color="#1f77b4", linewidth=1.2, linestyle="--",
                    label="shape error S(t) (relative to the leader)")
    if math.isfinite(tol):
        ax.axhline(tol, color="0.4", linestyle="-.", linewidth=1.0, label=f"tolerance {io.fmt(tol)} {io.unit()}")
    conv = io.dig(run, "metrics", "converged_step")
    if io.finite(conv):
        ax.axvline(conv, color="0.55", linewidth=1.0, label=f"converged (step {conv})")
    io.shade_faults(ax, run)
    io.mark_events(ax, run, annotate=True)
    for k, x in enumerate(io.dig(run, "metrics", "excursions") or []):
        length = x.get("length") if io.finite(x.get("length")) else steps - x["start"]
        ax.axvspan(x["start"] - 0.5, x["start"] + length - 0.5, ymin=0.0, ymax=0.03, color="black",
                   alpha=0.6, label="excursion after convergence (bar at the bottom)" if k == 0 else None)
    ax.set_xlim(-0.5, steps - 0.5)
    ax.set_ylim(bottom=floor * 0.5)
    ax.set_xlabel("step t")
    ax.set_ylabel("error (L, log scale)")
    ax.set_title("Formation and shape error (values below 1e-9 drawn at 1e-9)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7.5, borderaxespad=0.2)

    # Slot error per vessel in the path frame (the paper's three degrees of freedom).
    along, cross = _path_frame(run, poses)
    offsets = np.array(run["scenario"]["formation"]["offsets"], dtype=float)
    theta = float(run["scenario"]["reference"]["heading"])
    heading_error = np.angle(np.exp(1j * (poses[:, :, 2] - theta)))
    panels = [(along - offsets[None, :, 0], f"along-track slot error ({io.unit()})"),
              (cross - offsets[None, :, 1], f"cross-track slot error ({io.unit()})"),
              (heading_error, "heading error ψ − θ (rad)")]
    for c, (values, label) in enumerate(panels):
        a = fig.add_subplot(gs[1, c])
        io.shade_faults(a, run, label=False)
        for k, vid in enumerate(ids):
            a.plot(t, values[:, k], color=colors[k], linewidth=1.1, label=io.vessel_label(vid, len(ids)))
        a.axhline(0, color="black", linewidth=0.6)
        a.set_xlim(-0.5, steps - 0.5)
        a.set_xlabel("step t")
        a.set_ylabel(label)
        if c == 2 and not io.vessel_colorbar(fig, a, len(ids)):
            a.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7.5, borderaxespad=0)
    fig.suptitle(f"Formation error against step — {_title_tag(run)}")
    fig.subplots_adjust(left=0.07, right=0.8, top=0.91, bottom=0.08)
    path = io.save(fig, out_dir, f"formation_error_{tag}.png")
    caption = ("Top: formation error E(t) (largest distance of a vessel from its desired slot) "
               "and shape error S(t) (the same, measured relative to the leader) on a log scale, "
               "against the success tolerance")
    if io.fault_windows(run):
        caption += "; fault windows shaded red"
    if run.get("events"):
        caption += ("; link declarations (red dashed) and backup activations (green dotted) marked "
                    "with their links")
    caption += (". Bottom: each vessel's slot error along the path, across it and in heading "
                "(the three degrees of freedom of the paper's Fig. 6). " + _facts(run))
    return io.Figure(path, f"Formation error — {_title_tag(run)}", caption)


def _bounds_note(ax, lo, hi, data, unit):
    """Draws the input bounds if they are near the data, else says they were not reached."""
    finite = data[np.isfinite(data)]
    if not finite.size or not (math.isfinite(lo) and math.isfinite(hi)):
        return
    span = max(finite.max() - finite.min(), 1e-9)
    if finite.min() - lo < 0.5 * span or hi - finite.max() < 0.5 * span:
        ax.axhline(lo, color="0.3", linestyle="--", linewidth=0.9)
        ax.axhline(hi, color="0.3", linestyle="--", linewidth=0.9)
        ax.text(1.0, 1.01, f"bounds [{io.fmt(lo)}, {io.fmt(hi)}] {unit} dashed", ha="right",
                va="bottom", transform=ax.transAxes, fontsize=7.5, color="0.3")
    else:
        ax.text(1.0, 1.01, f"bounds [{io.fmt(lo)}, {io.fmt(hi)}] {unit}: not reached", ha="right",
                va="bottom", transform=ax.transAxes, fontsize=7.5, color="0.3")


def _per_vessel_panels(run, key, width, names, units, bounds, title, desired=None, overlay=None):
    plt = io.pyplot()
    steps = io.steps_of(run)
    t = np.arange(steps)
    ids = [v["id"] for v in run["vessels"]]
    colors = io.vessel_colors(len(ids))
    data = np.stack([io.vessel_array(v, key, width, steps) for v in run["vessels"]], axis=1)
    fig, axes = plt.subplots(width, 1, figsize=(10, 2.3 * width + 1.2), sharex=True)
    axes = np.atleast_1d(axes)
    for c in range(width):
        a = axes[c]
        io.shade_faults(a, run, label=(c == 0))
        for k, vid in enumerate(ids):
            a.plot(t, data[:, k, c], color=colors[k], linewidth=1.2, label=io.vessel_label(vid, len(ids)))
            if overlay is not None:
                a.plot(t, overlay[:, k, c], color=colors[k], linewidth=0.8, linestyle=":")
        if desired is not None and desired[c] is not None:
            a.axhline(desired[c], color="black", linestyle=":", linewidth=1.0,
                      label="desired (reference speed)" if c == 0 else None)
        if bounds is not None:
            _bounds_note(a, bounds[0][c], bounds[1][c], data[:, :, c], units[c])
        a.set_ylabel(f"{names[c]} ({units[c]})")
    if overlay is not None:
        axes[0].plot([], [], color="0.3", linestyle=":", linewidth=0.8, label="upper-layer command")
    axes[-1].set_xlabel("step t")
    axes[-1].set_xlim(-0.5, steps - 0.5)
    if io.vessel_colorbar(fig, list(axes), data.shape[1]):
        if axes[0].get_legend_handles_labels()[0]:
            axes[0].legend(loc="upper right", fontsize=7)
    else:
        axes[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7.5, borderaxespad=0)
    fig.suptitle(title)
    fig.subplots_adjust(left=0.09, right=0.8, top=0.92, bottom=0.07, hspace=0.18)
    return fig, data


def _bounds(run, layer, width):
    lo = io.dig(run, "scenario", layer, "input_min") or [None] * width
    hi = io.dig(run, "scenario", layer, "input_max") or [None] * width
    return [io.num(x) for x in lo], [io.num(x) for x in hi]


def plot_upper_input(run, out_dir, tag):
    speed = io.num(io.dig(run, "scenario", "reference", "speed"))
    fig, _ = _per_vessel_panels(
        run, "upper_input", 3, ["surge u", "sway v", "yaw rate r"], [f"{io.unit()}/s", f"{io.unit()}/s", "rad/s"],
        _bounds(run, "upper", 3), f"Upper-layer inputs u*(0|t) per vessel — {_title_tag(run)}",
        desired=[speed, 0.0, 0.0])
    path = io.save(fig, out_dir, f"upper_input_{tag}.png")
    return io.Figure(path, f"Upper-layer inputs — {_title_tag(run)}",
                     "The first term u*(0|t) = (u, v, r) of each vessel's optimal DMPC input sequence "
                     "at every step (paper Fig. 7), with the desired velocity (reference speed, 0, 0) "
                     "dotted and the input bounds (drawn when they come near the data).")


def _lower_output(run):
    """The velocity to show as the lower layer's output: an explicit lower-layer output if the
    run carries one, else velocity[] (the plant's ν; with the kinematic plant ν = command)."""
    for key in ("lower_output", "lower_velocity"):
        if all(key in v for v in run["vessels"]):
            return key, f"{key}[]"
    return "velocity", "velocity[]"


def plot_lower_output(run, out_dir, tag):
    key, source = _lower_output(run)
    steps = io.steps_of(run)
    velocity = np.stack([io.vessel_array(v, key, 3, steps) for v in run["vessels"]], axis=1)
    command = np.stack([io.vessel_array(v, "upper_input", 3, steps) for v in run["vessels"]], axis=1)
    same = np.allclose(velocity, command, equal_nan=True, atol=1e-12)
    speed = io.num(io.dig(run, "scenario", "reference", "speed"))
    what = "the lower layer's velocity state" if key == "lower_output" else "vessel velocity"
    fig, _ = _per_vessel_panels(
        run, key, 3, ["surge u", "sway v", "yaw rate r"], [f"{io.unit()}/s", f"{io.unit()}/s", "rad/s"], None,
        f"Lower-layer output: {what} per vessel — {_title_tag(run)}",
        desired=[speed, 0.0, 0.0], overlay=None if same else command)
    path = io.save(fig, out_dir, f"lower_output_{tag}.png")
    caption = f"The body velocity (u, v, r) from {source} (paper Fig. 8)"
    if key == "lower_output":
        caption += (": the velocity of the lower layer's own dynamic model as it tracks the upper-layer "
                    "command, whatever the plant")
    if not same:
        caption += "; the upper-layer command it tracks is dotted in the same colour"
    caption += "; the desired velocity (reference speed, 0, 0) dotted black."
    return io.Figure(path, f"Lower-layer output — {_title_tag(run)}", caption)


def plot_lower_input(run, out_dir, tag):
    vessel = run["scenario"].get("vessel", "paper")
    units = ["N", "N·m"] if vessel == "cybership2" else ["kg·L/s²", "kg·L²/s²"]
    fig, data = _per_vessel_panels(
        run, "lower_input", 2, ["thrust τ_u", "rudder τ_r"], units, _bounds(run, "lower", 2),
        f"Lower-layer inputs τ*(0|t) per vessel — {_title_tag(run)}")
    path = io.save(fig, out_dir, f"lower_input_{tag}.png")
    lo, hi = _bounds(run, "lower", 2)
    saturated = np.sum(np.isclose(np.abs(data), 1.0) if lo == [-1.0, -1.0] and hi == [1.0, 1.0]
                       else (np.isclose(data, np.array(lo)) | np.isclose(data, np.array(hi))))
    return io.Figure(path, f"Lower-layer inputs — {_title_tag(run)}",
                     f"The first term (τ_u, τ_r) of each vessel's lower-layer MPC input sequence "
                     f"(paper Fig. 9), with the input bounds dashed; {int(saturated)} of "
                     f"{int(np.isfinite(data).sum())} input values sit on a bound.")


def plot_residuals(run, out_dir, tag):
    plt = io.pyplot()
    steps = io.steps_of(run)
    receivers = [v for v in run["vessels"] if any(v.get("residuals") or [])]
    if not receivers:
        return None
    sigma = io.num(io.dig(run, "scenario", "pv", "sigma"))
    ids = [v["id"] for v in run["vessels"]]
    colors = io.vessel_colors(len(ids))
    n = len(receivers)
    cols = 2 if n > 1 else 1
    rows = int(math.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(11, 2.2 * rows + 1.4), sharex=True, squeeze=False)
    for a in axes.flat[n:]:
        a.axis("off")
    for idx, v in enumerate(receivers):
        a = axes.flat[idx]
        series = {}
        for t, entries in enumerate(v["residuals"]):
            for e in entries:
                series.setdefault(e["sender"], np.full(steps, np.nan))[t] = io.num(e["r"])
        io.shade_faults(a, run, label=False)
        for sender in sorted(series):
            k = ids.index(sender) if sender in ids else 0
            a.plot(np.arange(steps), series[sender], color=colors[k], marker="o", markersize=2.5,
                   linewidth=1.1, label=f"from USV {sender}")
        if math.isfinite(sigma):
            a.axhline(sigma, color="black", linestyle="--", linewidth=0.9, label=f"σ = {io.fmt(sigma)} {io.unit()}")
        for e in run.get("events") or []:
            if e["type"] == "link_declared_failed" and e.get("receiver") == v["id"]:
                a.axvline(e["step"], **io.EVENT_STYLES["link_declared_failed"])
                a.annotate(f"{io.arrow(e.get('sender'), v['id'])} declared", xy=(e["step"], 0.9),
                           xycoords=("data", "axes fraction"), xytext=(3, 0),
                           textcoords="offset points", fontsize=7, color=io.FAULT_COLOR)
            if e["type"] == "backup_activated" and e.get("receiver") == v["id"]:
                a.axvline(e["step"], **io.EVENT_STYLES["backup_activated"])
        a.set_title(f"at receiver USV {v['id']}", fontsize=9)
        a.set_ylabel(f"residual r ({io.unit()})")
        a.legend(loc="upper right", fontsize=7)
        a.set_xlim(-0.5, steps - 0.5)
    for a in axes[-1]:
        a.set_xlabel("step t")
    if n % cols:
        axes[-2][-1].tick_params(labelbottom=True)
        axes[-2][-1].set_xlabel("step t")
    fig.suptitle(f"Post-verification residuals rᵢⱼ(t) at each receiver — {_title_tag(run)}")
    fig.subplots_adjust(left=0.07, right=0.98, top=0.9, bottom=0.08, hspace=0.45, wspace=0.15)
    path = io.save(fig, out_dir, f"residuals_{tag}.png")
    return io.Figure(path, f"Post-verification residuals — {_title_tag(run)}",
                     "At each receiver, the residual rᵢⱼ(t) between each sender's reported position and "
                     "the position its previous accepted message predicted, against the detection "
                     "threshold σ; a residual at or above σ declares the link failed (red dashed; the "
                     "green dotted line marks the switch to a backup sender). Fault windows shaded. "
                     f"Largest residual: {io.fmt(_max_residual(run))} {io.unit()}; "
                     f"{sum(e['type'] == 'link_declared_failed' for e in run.get('events') or [])} "
                     f"declarations.")


def _max_residual(run):
    values = [io.num(e["r"]) for v in run["vessels"] for entries in v.get("residuals") or [] for e in entries]
    values = [x for x in values if math.isfinite(x)]
    return max(values) if values else None


def plot_run(run, out_dir, tag=None, marker_every=14):
    """Writes every figure of one run; returns the list of io.Figure."""
    tag = tag or io.run_tag(run)
    figures = [plot_trajectory(run, out_dir, tag, marker_every),
               plot_formation_error(run, out_dir, tag)]
    if all("upper_input" in v for v in run["vessels"]):
        figures.append(plot_upper_input(run, out_dir, tag))
    key, _ = _lower_output(run)
    if all(key in v for v in run["vessels"]):
        figures.append(plot_lower_output(run, out_dir, tag))
    if all("lower_input" in v for v in run["vessels"]):
        figures.append(plot_lower_input(run, out_dir, tag))
    residuals = plot_residuals(run, out_dir, tag)
    if residuals:
        figures.append(residuals)
    return figures


def main():
    parser = io.make_parser(__doc__.split("\n")[0], __doc__.split("\n", 1)[1])
    parser.add_argument("runs", nargs="+", metavar="RUN.json", help="usvdmpc.run/2 files")
    parser.add_argument("--out-dir", required=True, help="directory for the PNG files (created)")
    parser.add_argument("--tag", help="file-name suffix instead of <scenario>_<algorithm> (one run only)")
    parser.add_argument("--marker-every", type=int, default=14, metavar="STEPS",
                        help="trajectory markers and formation outlines every STEPS steps (default 14)")
    args = parser.parse_args()
    if args.tag and len(args.runs) > 1:
        parser.error("--tag needs exactly one RUN.json")
    runs = [io.load_run(p) for p in args.runs]
    io.ensure_dir(args.out_dir)
    tags = [args.tag or io.run_tag(r) for r in runs]
    for i, tag in enumerate(tags):
        if tags.count(tag) > 1:
            tags[i] = f"{tag}_{i + 1}"
    for run, tag in zip(runs, tags):
        for figure in plot_run(run, args.out_dir, tag, args.marker_every):
            print(figure.path)
    return 0


if __name__ == "__main__":
    io.run_main(main)
