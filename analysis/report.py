#!/usr/bin/python3
"""A Markdown report of usvdmpc results: every figure, with what it shows, and a table per sweep.

Draws the figures itself (with plot_run, compare_algorithms and plot_sweep) into --fig-dir
(default: a `figures/` directory beside the report) and writes the report, linking the figures
and data files by paths relative to it, e.g.

    report.py --out results/report.md \\
        --run results/paper.json \\
        --compare results/paper_faults_dmpc_pv.json results/paper_faults_decentralized.json \\
                  results/paper_faults_dmpc_no_pv.json \\
        --summary results/sigma_sweep_summary.json --trials results/sigma_sweep_trials.jsonl
"""

import datetime
import math
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ beside the scripts
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import usvdmpc_io as io  # noqa: E402
import compare_algorithms  # noqa: E402
import compare_cells  # noqa: E402
import plot_run  # noqa: E402
import plot_sweep  # noqa: E402

GLOSSARY = """\
- **Length unit L**: the paper's numbers are used as they stand (the paper writes cm); speeds
  are in L/s, angles in rad, time in steps of T = `dt` seconds (paper: 2 s).
- **Formation error E(t)**: the largest distance of a vessel from its desired slot (the leader's
  reference point plus the slot offset); **shape error S(t)**: the same measured relative to the
  leader's actual position.
- **Success** (per trial): converged (E within the tolerance, default 0.1 L, for `hold` steps)
  within `settle_within` steps, every fault recovered within `recover_within` steps, final E
  within the tolerance, nothing diverged.
- **Post-verification** (Algorithm 1 only): each receiver compares a sender's reported position
  with the position the sender's previous message predicted; the detector (`threshold`: r ≥ σ;
  `cusum`, `window`: a statistic of the residuals against its own threshold) declares the link
  failed, and the receiver switches to a backup sender. **Detection**: a declaration on a link
  that a fault corrupts while the fault is active; **late detection**: none while active but
  one within `recover_within` steps after it stopped (the corruption was seen only when it
  ended; reported apart, never counted as a detection); **detection delay**: steps from the
  fault's start to the detection; **false alarm**: a declaration that is neither.
- **Onset**: the first step of a fault's window [start, end + recover_within) with E above the
  tolerance; **recovery steps**: from the fault's start to the step from which E stays in band
  to the end of that window (0: E never left it; — : still out of band at its end);
  **out of band**: steps of the window with E above the tolerance.
- **Excursion**: after convergence, a run of steps out of band until E is back in band for
  `hold` steps; one still open at the last step is **unrecovered**. **Isolated**: a follower
  left with no healthy sender at the end (it dead-reckons the reference; an isolated fleet can
  look in formation, so it is reported beside success).
- **Solve times**: the wall time of each solve, and the thread's CPU time of each simulation
  step (all its solves; one CPU clock read per step). Wall time also holds the time the thread
  waited for a core (wall − CPU per step), whose share is the **preempted fraction**: a
  wall-time tail with a high preempted fraction is the machine's, not the solver's.
- **Rates** carry Wilson 95% intervals `[lo, hi]`; "—" means not applicable (e.g. detection
  rates of algorithms without post-verification) or no data.
- **Algorithms** (paper §5.2): Algorithm 1 = `dmpc_pv` (DMPC with post-verification),
  Algorithm 2 = `decentralized` (no neighbour terms), Algorithm 3 = `dmpc_no_pv` (the DMPC of
  the paper's reference [40], no post-verification).
"""


class Report:
    def __init__(self, path):
        self.path = path
        self.dir = os.path.dirname(os.path.abspath(path))
        self.lines = []
        self.figure_count = 0
        self.figures = []

    def add(self, text=""):
        self.lines.append(text)

    def rel(self, path):
        return os.path.relpath(os.path.abspath(path), self.dir).replace(os.sep, "/")

    def figure(self, fig):
        self.figure_count += 1
        self.figures.append(fig)
        self.add(f"![{_md(fig.title)}]({self.rel(fig.path)})")
        self.add("")
        self.add(f"*Figure {self.figure_count} ([{os.path.basename(fig.path)}]({self.rel(fig.path)})).* "
                 f"{_md(fig.caption)}")
        self.add("")

    def table(self, header, rows):
        self.add("| " + " | ".join(header) + " |")
        self.add("|" + "|".join("---" for _ in header) + "|")
        for row in rows:
            self.add("| " + " | ".join(_md(str(x)).replace("\n", " ") for x in row) + " |")
        self.add("")

    def write(self):
        text = "\n".join(self.lines).rstrip() + "\n"
        tmp = f"{self.path}.tmp.{os.getpid()}"
        try:
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(text)
            os.replace(tmp, self.path)
        except OSError as error:
            raise io.InputError(f"{self.path}: cannot write: {error.strerror}")


def _md(text):
    return str(text).replace("|", "\\|")


def _anchor(title):
    out = "".join(ch for ch in title.lower() if ch.isalnum() or ch in " -_").strip()
    return out.replace(" ", "-")


# ---------------------------------------------------------------------------------------------
# Runs


def _window_peak(run, fault):
    """The largest formation error over [start, end + recover_within) from the per-step series."""
    fe = [io.num(x) for x in run["formation_error"]]
    within = io.dig(run, "scenario", "success", "recover_within")
    end = int(fault["end"]) + (int(within) if io.finite(within) else 0)
    window = [v for v in fe[max(int(fault["start"]), 0):min(end, len(fe))] if math.isfinite(v)]
    return max(window) if window else None


def run_section(report, run, figures):
    sc = run["scenario"]
    m = run.get("metrics") or {}
    title = f"{sc.get('name', 'run')} — {io.algorithm_label(sc.get('algorithm'))}, {sc.get('plant', 'kinematic')} plant"
    report.add(f"### {title}")
    report.add("")
    report.add(f"Data: [{os.path.basename(run['_path'])}]({report.rel(run['_path'])}). "
               f"{len(run['vessels'])} vessels, {io.steps_of(run)} steps of {io.fmt(run['dt'])} s, "
               f"vessel model `{sc.get('vessel', 'paper')}`, horizon N_p = {io.dig(sc, 'horizon', 'np')}, "
               f"N_c = {io.dig(sc, 'horizon', 'nc')}, σ = {io.fmt(io.dig(sc, 'pv', 'sigma'))} {io.unit()}.")
    faults = sc.get("faults") or []
    report.add("Faults: " + ("; ".join(io.fault_label(f, i) for i, f in enumerate(faults)) if faults else "none") + ".")
    report.add("")
    ex = m.get("excursions") or []
    report.table(["converged step", f"final E ({io.unit()})", f"peak E after convergence ({io.unit()})", f"RMS E ({io.unit()})",
                  "excursions (longest, steps)", "false alarms", "isolated vessels", "success"],
                 [[io.fmt(m.get("converged_step")), io.fmt(m.get("final_formation_error")),
                   io.fmt(m.get("peak_formation_error")), io.fmt(m.get("rms_formation_error")),
                   f"{len(ex)} ({io.fmt(m.get('longest_excursion'))}{', open at the end' if m.get('unrecovered') else ''})",
                   io.fmt(m.get("false_alarms")), io.fmt(m.get("isolated_vessels")), io.fmt(m.get("success"))]])
    mf = m.get("faults") or []
    if mf:
        rows = []
        for i, f in enumerate(mf):
            fault = faults[i] if i < len(faults) else {}
            late = io.fmt(f.get("detected_late"))
            if f.get("detected_late"):
                late += f" ({io.fmt(f.get('late_after_end'))} after its end)"
            rows.append([i, io.fault_short(fault) if fault else "?",
                         io.fmt(f.get("detected")), io.fmt(f.get("detection_delay")), late,
                         io.fmt(f.get("onset")), io.fmt(f.get("recovery_steps")),
                         io.fmt(f.get("out_of_band_steps")), io.fmt(f.get("peak_formation_error"))])
        report.table(["fault", "what", "detected", "delay (steps)", "late", "onset (step)",
                      "recovery (steps)", "out of band (steps)", f"peak E in window ({io.unit()})"], rows)
    events = io.event_summary(run)
    if events:
        report.add("Post-verification events: " + "; ".join(events) + ".")
        report.add("")
    elif faults and sc.get("algorithm") == "dmpc_pv":
        report.add("Post-verification events: none.")
        report.add("")
    solver = run.get("solver") or {}
    timing = run.get("timing") or {}
    rows = []
    for layer in ("upper", "lower"):
        sv = solver.get(layer) or {}
        rows.append([layer, io.fmt(sv.get("count")),
                     f"{io.fmt(sv.get('p50_us'))} / {io.fmt(sv.get('p95_us'))} / {io.fmt(sv.get('p99_us'))} / {io.fmt(sv.get('max_us'))}",
                     io.fmt(sv.get("mean_iterations")), io.fmt(sv.get("failures")), io.fmt(sv.get("not_converged"))])
    if any(solver.get(layer) for layer in ("upper", "lower")):
        step = timing.get("step_cpu_us") or {}
        report.add("Solve times (µs, on this machine): the wall time of each solve per layer; the thread's CPU "
                   f"time per step (all solves of the step) p50 {io.fmt(step.get('p50'))}, p95 "
                   f"{io.fmt(step.get('p95'))}, max {io.fmt(step.get('max'))} µs; preempted fraction of the "
                   f"trial's wall time {io.fmt_rate(timing.get('preempted_fraction'))}.")
        report.add("")
        report.table(["layer", "solves", "wall p50 / p95 / p99 / max", "iterations/solve", "failures",
                      "not converged"], rows)
        mtr = io.dig(solver, "upper", "max_terminal_residual")
        if io.finite(mtr):
            report.add(f"Largest upper-layer terminal residual √w_T·‖z^p(N_p) − z_des(N_p)‖: {io.fmt(mtr)}.")
            report.add("")
    for fig in figures:
        report.figure(fig)


def _compare_highlights(runs):
    out = []
    for r in compare_algorithms._order(runs):
        m = r.get("metrics") or {}
        faults = r["scenario"].get("faults") or []
        peaks = [_window_peak(r, f) for f in faults]
        text = f"{r['scenario'].get('name')}, {io.algorithm_label(r['scenario'].get('algorithm'))}: " \
               f"{'success' if m.get('success') else 'failure'}"
        if peaks:
            text += ", largest formation error in the fault windows " + \
                    " and ".join(f"{io.fmt(p)} {io.unit()}" for p in peaks)
        dets = [f.get("detected") for f in m.get("faults") or []]
        if any(d is not None for d in dets):
            text += f", {sum(1 for d in dets if d)}/{len(dets)} faults detected"
        if m.get("false_alarms"):
            text += f", {m['false_alarms']} false alarms"
        out.append(text + ".")
    return out


def compare_section(report, runs, fig):
    runs = compare_algorithms._order(runs)
    sc = runs[0]["scenario"]
    faults = sc.get("faults") or []
    report.add(f"Scenario `{sc.get('name')}` with "
               + ("; ".join(io.fault_label(f, i) for i, f in enumerate(faults)) if faults else "no fault")
               + ", run once per algorithm. Data: "
               + ", ".join(f"[{os.path.basename(r['_path'])}]({report.rel(r['_path'])})" for r in runs) + ".")
    report.add("")
    header = ["algorithm", "success", "converged step", f"final E ({io.unit()})", "false alarms", "isolated"]
    for i, _ in enumerate(faults):
        header += [f"fault {i}: detected (delay)", f"fault {i}: recovery (steps)", f"fault {i}: max E in window ({io.unit()})"]
    rows = []
    for r in runs:
        m = r.get("metrics") or {}
        row = [io.algorithm_label(r["scenario"].get("algorithm")), io.fmt(m.get("success")),
               io.fmt(m.get("converged_step")), io.fmt(m.get("final_formation_error")),
               io.fmt(m.get("false_alarms")), io.fmt(m.get("isolated_vessels"))]
        mf = m.get("faults") or []
        for i, fault in enumerate(faults):
            f = mf[i] if i < len(mf) else {}
            det = io.fmt(f.get("detected"))
            if f.get("detected"):
                det += f" ({io.fmt(f.get('detection_delay'))})"
            elif f.get("detected_late"):
                det += " (late)"
            row += [det, io.fmt(f.get("recovery_steps")), io.fmt(_window_peak(r, fault))]
        rows.append(row)
    report.table(header, rows)
    report.add("\"max E in window\" is the largest formation error from the fault's start to "
               "`recover_within` steps after its end, read from the per-step series.")
    report.add("")
    report.figure(fig)


# ---------------------------------------------------------------------------------------------
# Sweeps


def sweep_section(report, summary, figures, trials_path=None, trials=None, paired=True):
    grid = plot_sweep.prepare(summary)
    by_cell = plot_sweep._trial_index(grid, trials, summary["_path"], trials_path) if trials else None
    spec = summary.get("sweep") or {}
    meta = summary.get("meta") or {}
    if spec.get("description"):
        report.add(str(spec["description"]))
        report.add("")
    base = spec.get("scenario")
    base_text = f"`{base}`" if isinstance(base, str) else "an inline scenario" if base else "?"
    report.add(f"Data: [{os.path.basename(summary['_path'])}]({report.rel(summary['_path'])})"
               + (f", per-trial records [{os.path.basename(trials_path)}]({report.rel(trials_path)})"
                  if trials_path else "") + ".")
    report.add("")
    if not summary.get("complete", True):
        report.add("**This sweep is incomplete** (interrupted): the numbers are those of the trials that ran.")
        report.add("")
    report.add(f"- Base scenario {base_text}; {len(grid.cells)} cells × "
               f"{meta.get('trials_per_cell', spec.get('trials', '?'))} trials, master seed "
               f"{spec.get('seed', meta.get('seed', '?'))} (common random numbers: trial k of every cell sees "
               f"the same draws and disturbances).")
    g = spec.get("grid")
    subgrids = g if isinstance(g, list) else [g] if isinstance(g, dict) else []
    for i, sub in enumerate(subgrids):
        if not isinstance(sub, dict):
            continue
        prefix = f"- Grid[{i}]: " if len(subgrids) > 1 else "- Grid: "
        report.add(prefix + "; ".join(
            f"`{k}` ∈ {{{', '.join(grid.label(k, v) for v in vals)}}}" for k, vals in sub.items()
            if isinstance(vals, list)) + ".")
    if len(subgrids) > 1:
        report.add("- A list of grids: every cell lists every sub-grid's keys; a value its own sub-grid does "
                   "not set is the base scenario's, marked \"(base)\" below.")
    random_spec = spec.get("random")
    if isinstance(random_spec, dict) and random_spec:
        report.add("- Drawn per trial: " + "; ".join(
            f"`{k}` ~ {_draw_text(v)}" for k, v in random_spec.items()) + ".")
    if meta:
        report.add(f"- Run: {io.fmt(meta.get('trials'))} trials on {io.fmt(meta.get('threads'))} threads in "
                   f"{io.fmt(meta.get('wall_seconds'))} s ({io.fmt(meta.get('trials_per_second'))} trials/s); "
                   f"usvdmpc {meta.get('version', '?')} (commit {str(meta.get('git_commit', '?'))[:12]}), "
                   f"{meta.get('compiler', '?')}, {meta.get('build_type', '?')} build, Ceres "
                   f"{meta.get('ceres_version', '?')}, Eigen {meta.get('eigen_version', '?')}; sweep hash "
                   f"`{meta.get('sweep_hash', '?')}`.")
    bad = [c for c in grid.cells if c.get("failed_trials") or c.get("invalid_trials")]
    if bad:
        report.add("- **Trials that did not complete**: " + "; ".join(
            f"cell {c['_index']}: {c.get('failed_trials', 0)} failed, {c.get('invalid_trials', 0)} invalid"
            for c in bad) + " (see the cells' `errors`).")
    report.add("")
    keys = grid.swept or grid.keys

    def params(c):
        out = []
        for k in keys:
            text = grid.label(k, c["params"].get(k))
            if grid.set_by(c, k) is False:
                text += " (base)"
            out.append(text)
        return out
    key_header = ["cell"] + [f"`{k}`" for k in keys]

    report.add("**Outcomes per cell** (per trial; Wilson 95% intervals):")
    report.add("")
    rows = []
    for c in grid.cells:
        r = plot_sweep.cell_rates(c)
        ex = c.get("excursions") or {}
        iso = c.get("isolated") or {}
        rows.append([c["_index"]] + params(c) + [
            io.fmt(c.get("trials")), _rate(r["success"]), _rate(r["isolated"]) + (
                f", {io.fmt(iso.get('vessels_mean'))}/trial" if io.finite(iso.get("vessels_mean")) and iso["vessels_mean"] > 0 else ""),
            _rate(r["excursion"]), _rate(r["unrecovered"]), _triple(ex.get("longest")),
            f"{io.fmt(io.dig(c, 'formation_error', 'peak', 'p50'))} / {io.fmt(io.dig(c, 'formation_error', 'peak', 'p95'))}",
            io.fmt(c.get("diverged"))])
    report.table(key_header + ["trials", "success", "isolated", "excursion", "unrecovered",
                               "longest excursion p50/p95/max (steps)", f"peak E p50/p95 ({io.unit()})", "diverged"], rows)

    fault_cells = [c for c in grid.cells if (c.get("faults_per_trial") or 0) > 0 or
                   io.finite(io.dig(c, "detection", "false_alarm_rate"))]
    if fault_cells:
        report.add("**Detection per cell**: detection and late detection per fault (declared while active / "
                   "only after it stopped), false alarms per trial; delays over the faults detected in time; "
                   "recovery over the faults that recovered; out of band over every fault.")
        report.add("")
        rows = []
        for c in fault_cells:
            r = plot_sweep.cell_rates(c)
            det = c.get("detection") or {}
            rec = c.get("recovery_steps") or {}
            faults = det.get("faults")
            recovered = "—"
            if io.finite(rec.get("recovered")) and io.finite(faults) and faults > 0:
                recovered = f"{int(rec['recovered'])}/{int(faults)}: {_triple(rec)}"
            rows.append([c["_index"]] + params(c) + [
                c.get("detector") or "—", io.fmt(faults), _rate(r["detection"]), _rate(r["late"]),
                _rate(r["false_alarm"]), _triple(det.get("delay_steps")), recovered,
                _triple(c.get("out_of_band_steps"))])
        report.table(key_header + ["detector", "faults", "detection", "late detection", "false alarms",
                                   "delay p50/p95/max", "recovered: p50/p95/max", "out of band p50/p95/max"], rows)

    report.add("**Solve times per cell** (µs): wall time per solve per layer (p50/p95/p99), the thread's "
               "CPU time per step (all solves of a step; not inflated by preemption) and the preempted "
               "fraction of the wall time.")
    report.add("")
    rows = []
    for c in grid.cells:
        row = [c["_index"]] + params(c)
        for layer in ("upper", "lower"):
            wall = io.dig(c, "solve_time_us", layer) or {}
            row += [f"{io.fmt(wall.get('p50'))} / {io.fmt(wall.get('p95'))} / {io.fmt(wall.get('p99'))}",
                    f"{io.fmt(io.dig(c, 'solver', layer, 'failures'))}/{io.fmt(io.dig(c, 'solver', layer, 'not_converged'))}"]
        step = io.dig(c, "cpu_time_us", "per_step") or {}
        row += [f"{io.fmt(step.get('p50'))} / {io.fmt(step.get('p95'))} / {io.fmt(step.get('p99'))}",
                io.fmt_rate(io.dig(c, "cpu_time_us", "preempted_fraction"))]
        rows.append(row)
    report.table(key_header + ["upper wall p50/p95/p99", "upper failures/not converged",
                               "lower wall p50/p95/p99", "lower failures/not converged",
                               "CPU per step p50/p95/p99", "preempted"], rows)
    roc_section(report, grid, by_cell)
    if trials and paired:
        paired_section(report, trials, trials_path)
    for fig in figures:
        report.figure(fig)


def paired_section(report, trials, trials_path):
    """Paired comparisons of the sweep's cells from its trials (compare_cells.py)."""
    t = compare_cells.Trials(trials, trials_path)
    pairs, what, left_out = compare_cells.auto_pairs(t)
    if not pairs:
        return
    results = [compare_cells.compare(t, a, b) for a, b in pairs]
    report.add(f"**Paired comparisons** ({what}; `analysis/compare_cells.py` on "
               f"[{os.path.basename(trials_path)}]({report.rel(trials_path)})): trial k sees the same draws in "
               "every cell, so trials pair by index. Success and detection: A's and B's rates over the paired "
               "trials (detection over the paired faults), the discordant pairs (A only / B only) and McNemar's "
               "exact two-sided p-value (false alarms: trials with one); peak formation error and detection delay: the mean paired difference "
               "B − A with a paired bootstrap 95% interval (10,000 resamples, seeded)"
               + (f"; {left_out} more pairs left out" if left_out else "") + ".")
    report.add("")
    rows = []
    for r in results:
        row = [t.label(r["a"]["cell"]), t.label(r["b"]["cell"]), r["paired_trials"]]
        for key in ("success", "detection", "false_alarm"):
            b = r[key]
            row.append("—" if not b else f"{io.fmt_rate(b['a_rate'])} / {io.fmt_rate(b['b_rate'])}; "
                                         f"{b['a_only']}/{b['b_only']}; p = {compare_cells.fmt_p(b['p_value'])}")
        for key in ("peak_formation_error", "detection_delay"):
            d = r["differences"][key]
            row.append("—" if not d["pairs"] else
                       f"{io.fmt(d['mean_difference'])}{io.fmt_ci(d['ci95'])} (n={d['pairs']})")
        rows.append(row)
    report.table(["A", "B", "paired trials", "success A / B; discordant; McNemar",
                  "detection A / B; discordant; McNemar", "false alarms A / B; discordant; McNemar",
                  "peak E: B − A [95%]", "delay: B − A [95%] (steps)"], rows)


def _rate(entry):
    rate, ci, count, n = entry
    text = io.fmt_rate(rate, ci)
    if text != "—" and io.finite(count) and io.finite(n):
        text += f" ({int(count)}/{int(n)})"
    return text


def _delay_text(cell, by_cell):
    """Delay p50/p95/max and, with the trials, the mean delay with its bootstrap 95% interval."""
    text = _triple(io.dig(cell, "detection", "delay_steps"))
    if by_cell is not None and cell is not None:
        delays = [f["detection_delay"] for rec in by_cell.get(cell["_index"], [])
                  for f in (io.completed(rec) or {}).get("faults") or [] if io.finite(f.get("detection_delay"))]
        if delays:
            mean = sum(delays) / len(delays)
            text += f"; mean {io.fmt(mean)}{io.fmt_ci(io.bootstrap_mean_ci(delays))}"
    return text


def roc_section(report, grid, by_cell):
    curves = [c for c in grid.summary.get("roc") or [] if c.get("points")]
    if not curves:
        return
    cells = grid.summary["cells"]
    labels = plot_sweep.curve_labels(grid, curves)
    report.add("**ROC curves** (the summary's `roc`): per curve its points, the area under the trapezoids "
               "through them from (0, 0) to (1, 1), and the operating points: the threshold with the highest "
               "detection rate whose false-alarm rate (point estimate) is at most 1% or 5%. Delays are in steps"
               + (", the mean with a bootstrap 95% interval over the cell's detected faults (10,000 resamples)"
                  if by_cell is not None else "") + ".")
    report.add("")
    for curve, label in zip(curves, labels):
        others = ", ".join(f"`{k}` = {grid.label(k, v)}" for k, v in curve["params"].items())
        report.add(f"*ROC {label}* — threshold `{curve['threshold_key']}`; AUC "
                   f"{io.fmt(curve.get('auc'), 3)}; false alarms from {curve.get('false_alarms_from', '?')}; "
                   f"other params: {others or 'none'}.")
        report.add("")
        ops = curve.get("operating_points") or {}
        marks = {}
        for key, text in (("fa_le_1pct", "≤ 1%"), ("fa_le_5pct", "≤ 5%")):
            if isinstance(ops.get(key), dict):
                marks.setdefault(ops[key].get("cell"), []).append(text)
        rows = []
        for p in sorted(curve["points"], key=lambda p: p["threshold"]):
            cell = cells[p["cell"]] if isinstance(p.get("cell"), int) and p["cell"] < len(cells) else None
            twin = p.get("twin_cell")
            rows.append([io.fmt(p["threshold"]), p.get("cell"), twin if twin is not None else f"{p.get('cell')} (same)",
                         io.fmt_rate(p.get("detection_rate"), p.get("detection_ci95")) +
                         (f" ({p.get('detected')}/{p.get('faults')})" if io.finite(p.get("faults")) else ""),
                         io.fmt_rate(p.get("late_rate"), p.get("late_ci95")),
                         io.fmt_rate(p.get("false_alarm_rate"), p.get("false_alarm_ci95")) +
                         (f" ({p.get('false_alarm_trials')}/{p.get('trials')})" if io.finite(p.get("trials")) else ""),
                         _delay_text(cell, by_cell), ", ".join(marks.get(p.get("cell"), [])) or ""])
        report.table([f"`{curve['threshold_key']}`", "cell", "false alarms from cell", "detection",
                      "late detection", "false alarms", "delay p50/p95/max", "operating point"], rows)
        rows = []
        for key, text, limit in (("fa_le_1pct", "≤ 1%", 0.01), ("fa_le_5pct", "≤ 5%", 0.05)):
            op = ops.get(key)
            if not isinstance(op, dict):
                rows.append([text, "none", "—", "—", "—", "—", "—", "—"])
                continue
            cell = cells[op["cell"]] if isinstance(op.get("cell"), int) and op["cell"] < len(cells) else None
            fa_ci = op.get("false_alarm_ci95")
            shown = ("yes" if fa_ci and io.finite(fa_ci[1]) and fa_ci[1] <= limit else
                     f"no (upper bound {io.fmt_rate(fa_ci[1])})" if fa_ci and io.finite(fa_ci[1]) else "—")
            rows.append([text, io.fmt(op.get("threshold")), op.get("cell"),
                         io.fmt_rate(op.get("detection_rate"), op.get("detection_ci95")),
                         io.fmt_rate(op.get("late_rate")), _delay_text(cell, by_cell),
                         io.fmt_rate(op.get("false_alarm_rate"), fa_ci), shown])
        report.table(["false alarms", f"`{curve['threshold_key']}`", "cell", "detection", "late",
                      "delay p50/p95/max", "false alarms", "upper bound within the limit"], rows)


def _triple(s):
    if not s or not any(io.finite(s.get(k)) for k in ("p50", "p95", "max")):
        return "—"
    return f"{io.fmt(s.get('p50'))} / {io.fmt(s.get('p95'))} / {io.fmt(s.get('max'))}"


def _draw_text(draw):
    if isinstance(draw, dict) and len(draw) == 1:
        kind, arg = next(iter(draw.items()))
        if kind in ("uniform", "uniform_int") and isinstance(arg, list) and len(arg) == 2:
            return f"{kind}[{io.fmt(arg[0])}, {io.fmt(arg[1])}]"
        if kind == "normal" and isinstance(arg, list) and len(arg) == 2:
            return f"normal(mean {io.fmt(arg[0])}, std {io.fmt(arg[1])})"
        if kind == "choice":
            return "a link of the normal topology" if arg == "edges" else \
                f"one of {{{', '.join(io.value_label('', a) for a in arg)}}}" if isinstance(arg, list) else str(arg)
    return io.value_label("", draw)


# ---------------------------------------------------------------------------------------------
# Benchmarks (optional: Google Benchmark JSON from scripts/bench.sh)


def bench_section(report, path):
    doc = io.load_plain_json(path)
    if not isinstance(doc, dict) or not isinstance(doc.get("benchmarks"), list):
        raise io.InputError(f"{path}: not a Google Benchmark JSON file (no \"benchmarks\" array)")
    report.add(f"Data: [{os.path.basename(path)}]({report.rel(path)}).")
    ctx = doc.get("context") or {}
    if ctx:
        report.add(f"Machine: {ctx.get('num_cpus', '?')} CPUs at {ctx.get('mhz_per_cpu', '?')} MHz, "
                   f"library build {ctx.get('library_build_type', '?')}, {ctx.get('date', '')}.")
    report.add("")
    rows = []
    for b in doc["benchmarks"]:
        if not isinstance(b, dict) or b.get("run_type") == "aggregate" and b.get("aggregate_name") != "median":
            continue
        unit = b.get("time_unit", "ns")
        rows.append([b.get("name", "?"), f"{io.fmt(b.get('real_time'))} {unit}", f"{io.fmt(b.get('cpu_time'))} {unit}",
                     io.fmt(b.get("p50_us")), io.fmt(b.get("p95_us")), io.fmt(b.get("p99_us")),
                     io.fmt(b.get("iterations_mean"))])
    report.table(["benchmark", "real time", "CPU time", "p50 µs", "p95 µs", "p99 µs", "iterations/solve"], rows)


# ---------------------------------------------------------------------------------------------


def main():
    parser = io.make_parser(__doc__.split("\n")[0], __doc__.split("\n", 1)[1])
    parser.add_argument("--out", default="results/report.md", help="the Markdown file (default results/report.md)")
    parser.add_argument("--fig-dir", help="where the figures go (default: figures/ beside the report)")
    parser.add_argument("--out-dir", help="directory for the report and its figures/ (sets --out to "
                                          "OUT_DIR/report.md)")
    parser.add_argument("--run", action="append", default=[], metavar="RUN.json",
                        help="a usvdmpc.run/2 file to report with its figures (repeatable)")
    parser.add_argument("--compare", nargs="+", metavar="RUN.json",
                        help="run files of one scenario, one per algorithm, compared side by side")
    parser.add_argument("--summary", action="append", default=[], metavar="SUMMARY.json",
                        help="a usvdmpc.summary/2 file (repeatable)")
    parser.add_argument("--trials", action="append", default=[], metavar="TRIALS.jsonl",
                        help="per-trial records, matched to --summary in order (repeatable)")
    parser.add_argument("--no-paired", action="store_true",
                        help="leave out the paired comparisons of cells that --trials otherwise adds")
    parser.add_argument("--bench", metavar="BENCH.json", help="Google Benchmark JSON (scripts/bench.sh)")
    parser.add_argument("--title", default="usvdmpc results", help="the report's title")
    args = parser.parse_args()
    if args.out_dir:
        args.out = os.path.join(args.out_dir, "report.md")
    if len(args.trials) > len(args.summary):
        parser.error("more --trials than --summary (they are matched in order)")
    if args.compare is not None and len(args.compare) < 2:
        parser.error("--compare needs at least two RUN.json files")
    if not (args.run or args.compare or args.summary or args.bench):
        parser.error("nothing to report: give --run, --compare, --summary or --bench")

    runs = [io.load_run(p) for p in args.run]
    compared = [io.load_run(p) for p in args.compare or []]
    summaries = [io.load_summary(p) for p in args.summary]
    trials = [io.load_trials(p) for p in args.trials] + [None] * (len(summaries) - len(args.trials))
    out_dir = os.path.dirname(os.path.abspath(args.out))
    io.ensure_dir(out_dir)
    fig_dir = io.ensure_dir(args.fig_dir or os.path.join(out_dir, "figures"))

    report = Report(args.out)
    report.add(f"# {args.title}")
    report.add("")
    report.add(f"Generated {datetime.datetime.now().strftime('%Y-%m-%d %H:%M')} by `analysis/report.py` "
               "from the JSON that `usvdmpc` wrote. The project simulates a formation of six unmanned "
               "surface vessels under the two-layer distributed MPC of Yang et al. (Drones 2023): an "
               "upper DMPC on the kinematic model plans each vessel's velocity, a lower MPC on the "
               "dynamic model computes thrust and rudder, and post-verification detects corrupted "
               "communication links and switches to backup links.")
    report.add("")
    report.add("**Terms.**")
    report.add("")
    report.add(GLOSSARY)
    sections = []
    sections.append("Key results")
    if compared:
        sections.append("Algorithms compared")
    if runs:
        sections.append("Single runs")
    for s in summaries:
        sections.append(f"Sweep {plot_sweep.sweep_name(s, s['_path'])}")
    if args.bench:
        sections.append("Solve-time benchmarks")
    report.add("Contents: " + " · ".join(f"[{s}](#{_anchor(s)})" for s in sections) + ".")
    report.add("")
    highlights_at = len(report.lines)
    highlights = []

    if compared:
        report.add("## Algorithms compared")
        report.add("")
        io.use_units_of(compared[0])
        fig = compare_algorithms.plot_compare(compared, fig_dir)
        compare_section(report, compared, fig)
        highlights += _compare_highlights(compared)
    if runs:
        report.add("## Single runs")
        report.add("")
        report.add("The paper's figures for each run: trajectories (paper Figs. 5, 10–12), formation "
                   "error (Fig. 6), upper-layer inputs (Fig. 7), lower-layer output and inputs (Figs. 8–9) "
                   "and, with post-verification, the residuals it tested.")
        report.add("")
        tags = [io.run_tag(r) for r in runs]
        for i, tag in enumerate(tags):
            if tags.count(tag) > 1:
                tags[i] = f"{tag}_{i + 1}"
        for run, tag in zip(runs, tags):
            io.use_units_of(run)
            run_section(report, run, plot_run.plot_run(run, fig_dir, tag))
            highlights.append(f"{run['scenario'].get('name')}, {io.algorithm_label(run['scenario'].get('algorithm'))}, "
                              f"{run['scenario'].get('plant', 'kinematic')} plant: {plot_run._facts(run)}")
    for summary, trial_records, trials_path in zip(summaries, trials, args.trials + [None] * len(summaries)):
        io.use_units_of(summary)
        name = plot_sweep.sweep_name(summary, summary["_path"])
        report.add(f"## Sweep {name}")
        report.add("")
        figures = plot_sweep.plot_sweep(summary, fig_dir, name, trial_records, trials_path=trials_path)
        sweep_section(report, summary, figures, trials_path, trial_records, not args.no_paired)
        pooled = plot_sweep.pool(summary["cells"])
        text = (f"Sweep {name}: {pooled['trials']} trials in {len(summary['cells'])} cells"
                + ("" if summary.get("complete", True) else " (incomplete)") + ".")
        for fig in figures:
            text += "".join(f" {f}" for f in fig.facts)
        highlights.append(text)
    if args.bench:
        report.add("## Solve-time benchmarks")
        report.add("")
        bench_section(report, args.bench)
    if highlights:
        block = ["## Key results", ""] + [f"- {h}" for h in highlights] + [""]
        report.lines[highlights_at:highlights_at] = block
    report.add("---")
    report.add(f"{report.figure_count} figures, in [{report.rel(fig_dir)}/]({report.rel(fig_dir)}/).")
    report.write()
    print(args.out)
    return 0


if __name__ == "__main__":
    io.run_main(main)
