#!/usr/bin/python3
"""Figures from a Monte Carlo sweep summary (usvdmpc.summary/1, from `usvdmpc sweep`).

Writes into --out-dir (NAME = --name, default the summary's file name without
"_summary"/".json"), each only when the sweep has what it needs:
  roc_NAME.png                     detection rate against false-alarm rate over σ, with Wilson 95%
                                   intervals as error bars, and both rates against σ (pv.sigma swept)
  success_heatmap_NAME_X_Y.png     success rate over every pair of swept keys X, Y (other keys
                                   pooled, or one panel per value with --split)
  success_rate_NAME_X.png          success rate against the single swept key X (one-key sweeps)
  detection_delay_NAME.png         detection-delay distribution per cell
  recovery_NAME.png                recovery-steps distribution per cell
  formation_error_NAME.png         peak and RMS formation-error distribution per cell
  solve_time_cdf_NAME.png          solve-time CDF per layer (approximate from the per-cell
                                   percentiles, exact from --trials if it carries the samples)
  solve_time_vs_horizon_NAME.png   solve time against N_p per layer (horizon.np swept)

Distributions come from the per-cell mean/p50/p95/max of the summary, or from the per-trial
records when --trials TRIALS.jsonl (from `usvdmpc sweep --trials-out`) is given.
"""

import itertools
import math
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ beside the scripts
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import usvdmpc_io as io  # noqa: E402

import numpy as np  # noqa: E402

SIGMA = "pv.sigma"
NP = "horizon.np"
MAX_SERIES = 6
MAX_PANELS = 12


# ---------------------------------------------------------------------------------------------
# The grid


class Grid:
    """The swept keys of a summary, their values in a sensible order, and cell look-up."""

    def __init__(self, summary, cells=None):
        self.summary = summary
        self.cells = summary["cells"] if cells is None else cells
        grid = io.dig(summary, "sweep", "grid")
        keys = []
        if isinstance(grid, dict):
            keys = [k for k in grid if any(k in c["params"] for c in self.cells)]
        elif isinstance(grid, list):  # a list of {"path"/"key", "values"} entries
            for entry in grid:
                if isinstance(entry, dict):
                    key = entry.get("path", entry.get("key"))
                    if isinstance(key, str):
                        keys.append(key)
        for c in self.cells:
            for k in c["params"]:
                if k not in keys:
                    keys.append(k)
        self.keys = keys
        self.values = {}
        for k in keys:
            seen = {}
            for c in self.cells:
                if k in c["params"]:
                    seen.setdefault(io.hashable(c["params"][k]), c["params"][k])
            vals = list(seen.values())
            if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
                vals.sort()
            elif k == "algorithm":
                vals.sort(key=lambda v: io.ALGORITHM_ORDER.index(v) if v in io.ALGORITHM_ORDER else 99)
            elif isinstance(grid, dict) and isinstance(grid.get(k), list):
                order = [io.hashable(v) for v in grid[k]]
                vals.sort(key=lambda v: order.index(io.hashable(v)) if io.hashable(v) in order else 99)
            self.values[k] = vals
        self.swept = [k for k in keys if len(self.values[k]) > 1]

    def subset(self, cells):
        """The same grid over some of its cells (keys constant over them are no longer swept)."""
        return Grid(self.summary, cells)

    def constant(self):
        """(key, value) pairs of the grid's keys that take one value over these cells but vary in
        the whole sweep."""
        full = Grid(self.summary)
        return [(k, self.values[k][0]) for k in self.keys
                if len(self.values[k]) == 1 and k in full.swept]

    def numeric(self, key):
        return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in self.values[key])

    def label(self, key, value):
        if key == "algorithm" and value in io.ALGORITHMS:
            return f"{io.ALGORITHMS[value][0]} ({value})"
        if key == "faults" and isinstance(value, list) and value:
            # Fields of the faults that the sweep draws per trial are not the grid's values.
            random_spec = io.dig(self.summary, "sweep", "random")
            drawn = {}
            for path in (random_spec if isinstance(random_spec, dict) else {}):
                if path.startswith("faults[") and "]." in path:
                    index, field = path[len("faults["):].split("].", 1)
                    drawn.setdefault(index, []).append(field)
            if drawn:
                parts = []
                for i, f in enumerate(value):
                    fields = drawn.get(str(i))
                    kind = f.get("type", "?") if isinstance(f, dict) else "?"
                    parts.append(f"{kind} fault, drawn {'/'.join(fields)}" if fields else
                                 io.fault_short(f) if isinstance(f, dict) else str(f))
                return "; ".join(parts)
        return io.value_label(key, value)

    def where(self, pairs):
        return [c for c in self.cells
                if all(io.hashable(c["params"].get(k)) == io.hashable(v) for k, v in pairs)]

    def primary(self):
        """The key for the x axis of per-cell plots."""
        for k in (SIGMA, NP):
            if k in self.swept:
                return k
        numeric = [k for k in self.swept if self.numeric(k)]
        if numeric:
            return max(numeric, key=lambda k: len(self.values[k]))
        return self.swept[0] if self.swept else None

    def split(self, exclude):
        """Series keys (colours, product ≤ MAX_SERIES) and panel keys for the swept keys not in
        exclude; algorithm first, then keys with fewer values."""
        rest = [k for k in self.swept if k not in exclude]
        rest.sort(key=lambda k: (k != "algorithm", len(self.values[k])))
        series, panels, product = [], [], 1
        for k in rest:
            if product * len(self.values[k]) <= MAX_SERIES:
                series.append(k)
                product *= len(self.values[k])
            else:
                panels.append(k)
        return series, panels

    def combos(self, keys):
        return [list(zip(keys, combo)) for combo in itertools.product(*(self.values[k] for k in keys))]

    def combo_label(self, pairs, short=False):
        if not pairs:
            return "all cells"
        if short:
            return ", ".join(self.label(k, v) if isinstance(v, str) else f"{_short_key(k)}={self.label(k, v)}"
                             for k, v in pairs)
        return ", ".join(f"{k} = {self.label(k, v)}" for k, v in pairs)


def _short_key(key):
    return {"pv.sigma": "σ", "horizon.np": "N_p", "horizon.nc": "N_c"}.get(key, key.split(".")[-1])


# ---------------------------------------------------------------------------------------------
# Pooling counts over cells (the Wilson interval of pooled counts; rates are never averaged)


def _count(block, count_key, rate_key, n):
    if not isinstance(block, dict):
        return None
    k = block.get(count_key)
    if io.finite(k):
        return int(k)
    rate = block.get(rate_key)
    if io.finite(rate) and n:
        return int(round(rate * n))
    return None


def pool(cells):
    """Pooled counts and Wilson intervals: success per trial, detection per fault, false alarm
    per trial (None where no cell in the pool has the number)."""
    out = {"trials": 0, "success": 0, "success_n": 0, "detected": 0, "faults": 0,
           "false_alarm": 0, "fa_n": 0, "cells": len(cells)}
    for c in cells:
        n = int(c.get("trials") or 0)
        out["trials"] += n
        s = _count(c.get("success"), "count", "rate", n)
        if s is not None:
            out["success"] += s
            out["success_n"] += n
        det = c.get("detection") or {}
        # A rate is null where post-verification is off: such cells add nothing to detection.
        faults = det.get("faults")
        if io.finite(faults) and faults > 0 and io.finite(det.get("rate")):
            d = _count(det, "detected", "rate", int(faults))
            if d is not None:
                out["detected"] += d
                out["faults"] += int(faults)
        if io.finite(det.get("false_alarm_rate")):
            f = _count(det, "false_alarm_trials", "false_alarm_rate", n)
            if f is not None:
                out["false_alarm"] += f
                out["fa_n"] += n

    def rate(k, m):
        return (k / m, io.wilson(k, m)) if m else (None, None)

    out["success_rate"], out["success_ci"] = rate(out["success"], out["success_n"])
    out["detection_rate"], out["detection_ci"] = rate(out["detected"], out["faults"])
    out["fa_rate"], out["fa_ci"] = rate(out["false_alarm"], out["fa_n"])
    return out


def _err(rate, ci):
    if rate is None or ci is None:
        return [[0], [0]]
    return [[max(rate - ci[0], 0)], [max(ci[1] - rate, 0)]]


# ---------------------------------------------------------------------------------------------
# ROC


def plot_roc(grid, out_dir, name):
    plt = io.pyplot()
    if SIGMA not in grid.keys or len(grid.values[SIGMA]) < 2:
        return None
    group_keys = [k for k in grid.swept if k in ("algorithm", "pv.detector", "pv.residual")]

    def has_fault(c):
        faults = io.dig(c, "detection", "faults")
        return io.finite(faults) and faults > 0

    def presence_key(k):
        """A key whose values only separate cells with faults from fault-free ones: it is not
        pooled, it says where each rate comes from."""
        kinds = [{has_fault(c) for c in grid.where([(k, v)])} for v in grid.values[k]]
        return all(len(x) == 1 for x in kinds) and len(set().union(*kinds)) == 2
    pooled_keys = [k for k in grid.swept if k != SIGMA and k not in group_keys and not presence_key(k)]
    sigmas = grid.values[SIGMA]
    curves = []
    for pairs in grid.combos(group_keys) or [[]]:
        points = []
        for s in sigmas:
            cells = grid.where(pairs + [(SIGMA, s)])
            with_fault = [c for c in cells if io.finite(io.dig(c, "detection", "faults"))
                          and io.dig(c, "detection", "faults") > 0]
            fault_free = [c for c in cells if c not in with_fault]
            det = pool(with_fault)
            # False alarms per trial: from fault-free cells where the sweep has them (a clean
            # false-positive rate), else from every trial (alarms before/away from the fault).
            fa = pool(fault_free if any(io.finite(io.dig(c, "detection", "false_alarm_rate"))
                                        for c in fault_free) else cells)
            if det["detection_rate"] is None and fa["fa_rate"] is None:
                continue
            points.append((s, det, fa))
        if points:
            curves.append((pairs, points))
    if not curves:
        return None
    fa_source = "fault-free trials" if any(
        not (io.finite(io.dig(c, "detection", "faults")) and io.dig(c, "detection", "faults") > 0)
        and io.finite(io.dig(c, "detection", "false_alarm_rate")) for c in grid.cells) else "all trials"

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 5.8), gridspec_kw={"width_ratios": [1.0, 1.15]})
    cmap = plt.get_cmap("tab10")
    for i, (pairs, points) in enumerate(curves):
        color = cmap(i % 10)
        label = grid.combo_label(pairs, short=True) if pairs else "post-verification, all cells"
        xs = [p[2]["fa_rate"] for p in points]
        ys = [p[1]["detection_rate"] for p in points]
        ok = [j for j in range(len(points)) if xs[j] is not None and ys[j] is not None]
        if ok:
            xerr = np.hstack([_err(xs[j], points[j][2]["fa_ci"]) for j in ok])
            yerr = np.hstack([_err(ys[j], points[j][1]["detection_ci"]) for j in ok])
            ax.errorbar([xs[j] for j in ok], [ys[j] for j in ok], xerr=xerr, yerr=yerr, color=color,
                        marker="o", markersize=5, linewidth=1.4, capsize=3, label=label)
            # One label per distinct point: σ values that land on the same rates share it.
            at = {}
            for j in ok:
                at.setdefault((round(xs[j], 6), round(ys[j], 6)), []).append(io.fmt(points[j][0]))
            for (x, y), sig in at.items():
                ax.annotate("σ=" + ", ".join(sig), xy=(x, y), xytext=(5, -11 - 9 * i),
                            textcoords="offset points", fontsize=7.5, color=color)
        # Right: both rates against σ.
        s = [p[0] for p in points]
        for rate_key, ci_key, src, style, what in (
                ("detection_rate", "detection_ci", 1, "-", "detection rate (per fault)"),
                ("fa_rate", "fa_ci", 2, "--", f"false-alarm rate (per trial, {fa_source})")):
            vals = [(s[j], points[j][src][rate_key], points[j][src][ci_key]) for j in range(len(points))
                    if points[j][src][rate_key] is not None]
            if not vals:
                continue
            bx.errorbar([v[0] for v in vals], [v[1] for v in vals],
                        yerr=np.hstack([_err(v[1], v[2]) for v in vals]), color=color, linestyle=style,
                        marker="o" if src == 1 else "s", markersize=4.5, capsize=3, linewidth=1.3,
                        label=f"{what}" + (f" — {label}" if len(curves) > 1 else ""))
    ax.plot([0, 1], [0, 1], color="0.6", linestyle=":", linewidth=1.0, label="chance (detection = false alarm)")
    ax.set_xlim(-0.03, 1.03)
    ax.set_ylim(-0.03, 1.05)
    ax.set_xlabel(f"false-alarm rate (fraction of {fa_source} with a false declaration)")
    ax.set_ylabel("detection rate (fraction of faults detected)")
    ax.set_title("ROC over the detection threshold σ")
    ax.legend(loc="best", fontsize=8)
    if grid.numeric(SIGMA) and min(grid.values[SIGMA]) > 0 and \
            max(grid.values[SIGMA]) / min(grid.values[SIGMA]) > 20:
        bx.set_xscale("log")
        io.nice_log_ticks(bx, "x")
    if grid.numeric(SIGMA) and len(sigmas) <= 12:
        import matplotlib.ticker as ticker
        bx.xaxis.set_major_locator(ticker.FixedLocator(sigmas))
        bx.xaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        bx.xaxis.set_minor_formatter(ticker.NullFormatter())
    bx.set_ylim(-0.03, 1.05)
    bx.set_xlabel("detection threshold σ (L)")
    bx.set_ylabel("rate (Wilson 95% interval)")
    bx.set_title("Detection and false-alarm rates against σ")
    bx.legend(loc="best", fontsize=7.5)
    pooled = f"; pooled over {', '.join(pooled_keys)}" if pooled_keys else ""
    fig.suptitle(f"Post-verification ROC — {name} (error bars: Wilson 95% intervals{pooled})")
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    path = io.save(fig, out_dir, f"roc_{name}.png")
    best = _best_sigma(curves)
    caption = (f"Left: for each σ, the fraction of faults detected against the fraction of {fa_source} "
               f"with at least one false declaration (each point labelled with its σ; error bars are "
               f"Wilson 95% intervals on the pooled counts{pooled}). Right: the same two rates against "
               f"σ. A good threshold sits top-left: every fault caught, no false alarm.")
    if best:
        caption += f" {best}"
    return io.Figure(path, f"ROC over σ — {name}", caption, facts=[best] if best else [])


def _best_sigma(curves):
    """The σ maximizing detection − false-alarm (Youden's J), per curve, as a sentence."""
    out = []
    for pairs, points in curves:
        scored = [(p[1]["detection_rate"] - p[2]["fa_rate"], p[0], p) for p in points
                  if p[1]["detection_rate"] is not None and p[2]["fa_rate"] is not None]
        if not scored:
            continue
        j, s, p = max(scored, key=lambda x: (x[0], -x[1]))
        who = f" for {', '.join(io.value_label(k, v) for k, v in pairs)}" if pairs else ""
        out.append(f"Largest detection − false-alarm rate{who}: σ = {io.fmt(s)} "
                   f"(detection {io.fmt_rate(p[1]['detection_rate'])}, false alarms "
                   f"{io.fmt_rate(p[2]['fa_rate'])}).")
    return " ".join(out)


# ---------------------------------------------------------------------------------------------
# Success


def _heat(ax, grid, kx, ky, cells, plt):
    xs, ys = grid.values[kx], grid.values[ky]
    rate = np.full((len(ys), len(xs)), np.nan)
    text = [["" for _ in xs] for _ in ys]
    for i, vy in enumerate(ys):
        for j, vx in enumerate(xs):
            sub = [c for c in cells if io.hashable(c["params"].get(kx)) == io.hashable(vx)
                   and io.hashable(c["params"].get(ky)) == io.hashable(vy)]
            p = pool(sub)
            if p["success_rate"] is not None:
                rate[i, j] = p["success_rate"]
                lo, hi = p["success_ci"]
                text[i][j] = f"{100 * p['success_rate']:.0f}%\n[{100 * lo:.0f}, {100 * hi:.0f}]\nn={p['success_n']}"
    cmap = plt.get_cmap("RdYlGn")
    im = ax.imshow(rate, vmin=0, vmax=1, cmap=cmap, aspect="auto", origin="lower")
    size = 9 if len(xs) * len(ys) <= 30 else 7
    for i in range(len(ys)):
        for j in range(len(xs)):
            if text[i][j]:
                ax.text(j, i, text[i][j], ha="center", va="center", fontsize=size,
                        color=_text_color(cmap(rate[i, j])))
            else:
                ax.text(j, i, "no data", ha="center", va="center", fontsize=size, color="0.4")
    for j in range(len(xs) + 1):
        ax.axvline(j - 0.5, color="white", linewidth=1.5)
    for i in range(len(ys) + 1):
        ax.axhline(i - 0.5, color="white", linewidth=1.5)
    ax.set_xticks(range(len(xs)))
    ax.set_xticklabels([_tick(grid.label(kx, v)) for v in xs], rotation=0 if len(xs) <= 6 else 45,
                       ha="center" if len(xs) <= 6 else "right", fontsize=8)
    ax.set_yticks(range(len(ys)))
    ax.set_yticklabels([_tick(grid.label(ky, v)) for v in ys], fontsize=8)
    ax.set_xlabel(io.key_label(kx))
    ax.set_ylabel(io.key_label(ky))
    ax.grid(False)
    return im


def _text_color(rgba):
    """Black on light cells, white on dark ones (by luminance)."""
    r, g, b = rgba[:3]
    return "black" if 0.299 * r + 0.587 * g + 0.114 * b > 0.5 else "white"


def _tick(text, width=22):
    if len(text) <= width:
        return text
    words, lines, line = text.replace(",", ", ").split(), [], ""
    for w in words:
        if len(line) + len(w) + 1 > width and line:
            lines.append(line)
            line = w
        else:
            line = f"{line} {w}".strip()
    lines.append(line)
    return "\n".join(lines[:3]) + ("…" if len(lines) > 3 else "")


def plot_success(grid, out_dir, name, pairs=None, split=False):
    plt = io.pyplot()
    figures = []
    swept = grid.swept
    if len(swept) == 1:
        k = swept[0]
        fig, ax = plt.subplots(figsize=(10, 5.5))
        vals = grid.values[k]
        ps = [pool(grid.where([(k, v)])) for v in vals]
        x = np.arange(len(vals))
        rates = [p["success_rate"] if p["success_rate"] is not None else np.nan for p in ps]
        err = np.hstack([_err(p["success_rate"], p["success_ci"]) for p in ps])
        ax.bar(x, rates, color="#4c9f70", alpha=0.8)
        ax.errorbar(x, rates, yerr=err, fmt="none", ecolor="black", capsize=4)
        for xi, p in zip(x, ps):
            ax.text(xi, 1.02, f"n={p['success_n']}", ha="center", fontsize=8)
        ax.set_xticks(x)
        ax.set_xticklabels([_tick(grid.label(k, v)) for v in vals], fontsize=8)
        ax.set_ylim(0, 1.1)
        ax.set_xlabel(io.key_label(k))
        ax.set_ylabel("success rate (Wilson 95% interval)")
        ax.set_title(f"Success rate against {k} — {name}")
        path = io.save(fig, out_dir, f"success_rate_{name}_{io.safe_name(k)}.png")
        figures.append(io.Figure(path, f"Success rate against {k} — {name}",
                                 f"Fraction of trials that succeed (converged, every fault recovered in time, "
                                 f"nothing diverged; SPEC §11) for each value of {k}, with Wilson 95% intervals."))
        return figures
    if pairs is None:
        pairs = list(itertools.combinations(swept, 2))
    for kx, ky in pairs:
        if kx not in grid.keys or ky not in grid.keys:
            raise io.InputError(f"{grid.summary['_path']}: --heatmap {kx},{ky}: not grid keys "
                                f"(swept: {', '.join(swept)})")
        others = [k for k in swept if k not in (kx, ky)]
        # σ on x if it is one of the two, else a numeric key, else the one with more values.
        if ky == SIGMA or (kx != SIGMA and (
                (not grid.numeric(kx) and grid.numeric(ky)) or
                (grid.numeric(kx) == grid.numeric(ky) and len(grid.values[ky]) > len(grid.values[kx])))):
            kx, ky = ky, kx
        panels = grid.combos(others) if (split and others) else [[]]
        if len(panels) > MAX_PANELS:
            io.warn(f"success heat map {kx} × {ky}: {len(panels)} panels, drawing the first {MAX_PANELS}")
            panels = panels[:MAX_PANELS]
        cols = min(len(panels), 3)
        rows = int(math.ceil(len(panels) / cols))
        w = max(6.5, 1.25 * len(grid.values[kx]) + 3.5)
        h = max(4.5, 0.75 * len(grid.values[ky]) + 2.5)
        fig, axes = plt.subplots(rows, cols, figsize=(min(w * cols, 20), min(h * rows, 16)), squeeze=False)
        im = None
        for a, fixed in zip(axes.flat, panels):
            im = _heat(a, grid, kx, ky, grid.where(fixed), plt)
            if fixed:
                a.set_title(grid.combo_label(fixed), fontsize=9)
        for a in axes.flat[len(panels):]:
            a.axis("off")
        fig.colorbar(im, ax=axes.ravel().tolist(), label="success rate", fraction=0.04, pad=0.03)
        pooled = (f"pooled over {', '.join(others)}" if others and not split else
                  f"one panel per {', '.join(others)}" if others else "")
        fig.suptitle(f"Success rate over {kx} × {ky} — {name}" + (f" ({pooled})" if pooled else ""))
        fname = f"success_heatmap_{name}_{io.safe_name(kx)}_{io.safe_name(ky)}.png"
        path = io.save(fig, out_dir, fname)
        figures.append(io.Figure(
            path, f"Success rate over {kx} × {ky} — {name}",
            f"Each square: the fraction of trials that succeed (SPEC §11) for one value of {kx} "
            f"(horizontal) and {ky} (vertical), with its Wilson 95% interval and trial count"
            + (f"; {pooled}" if pooled else "") + ". Green is good."))
    return figures


# ---------------------------------------------------------------------------------------------
# Per-cell distributions (from percentiles, or from the trials)


def _trial_index(grid, trials):
    """Maps cell index → list of trial records; accepts `cell` as an index or a params object."""
    by_cell = {}
    index_of = {io.hashable(c["params"]): i for i, c in enumerate(grid.cells)}
    for rec in trials:
        cell = rec.get("cell", rec.get("cell_index"))
        if isinstance(cell, dict):
            cell = index_of.get(io.hashable(cell.get("params", cell)))
        elif not isinstance(cell, int) and isinstance(rec.get("params"), dict):
            cell = index_of.get(io.hashable(rec["params"]))
        if isinstance(cell, int) and 0 <= cell < len(grid.cells):
            by_cell.setdefault(cell, []).append(rec)
    return by_cell


def _trial_metrics(rec):
    return rec.get("metrics") if isinstance(rec.get("metrics"), dict) else rec


def _trial_values(rec, what):
    m = _trial_metrics(rec)
    if what == "delay":
        return [f.get("detection_delay") for f in m.get("faults") or [] if io.finite(f.get("detection_delay"))]
    if what == "recovery":
        return [f.get("recovery_steps") for f in m.get("faults") or [] if io.finite(f.get("recovery_steps"))]
    if what in ("peak", "rms", "final"):
        v = m.get(f"{what}_formation_error")
        return [v] if io.finite(v) else []
    return []


def _distribution_figure(grid, out_dir, fname, title, ylabel, panels_spec, by_cell, caption, logy=False):
    """panels_spec: list of (panel title, getter(cell) → stats dict, trial 'what')."""
    plt = io.pyplot()
    full = grid
    active = []
    for c in grid.cells:
        if by_cell is not None:
            has = any(_trial_values(rec, what) for rec in by_cell.get(grid.cells.index(c), [])
                      for _, _, what in panels_spec)
        else:
            has = any(any(io.finite((getter(c) or {}).get(k)) for k in ("p50", "p95", "max", "mean"))
                      for _, getter, _ in panels_spec)
        if has:
            active.append(c)
    if not active:
        return None
    grid = full.subset(active)
    fixed = grid.constant()
    x_key = grid.primary()
    series_keys, facet_keys = grid.split([x_key] if x_key else [])
    facets = grid.combos(facet_keys) if facet_keys else [[]]
    if len(facets) > MAX_PANELS // max(len(panels_spec), 1):
        keep = max(MAX_PANELS // max(len(panels_spec), 1), 1)
        io.warn(f"{fname}: {len(facets)} panel groups, drawing the first {keep}")
        facets = facets[:keep]
    series = grid.combos(series_keys) if series_keys else [[]]
    xs = grid.values[x_key] if x_key else [None]
    nrows = len(panels_spec) * len(facets)
    fig, axes = plt.subplots(nrows, 1, figsize=(min(max(10, 0.9 * len(xs) * max(len(series), 1) + 3), 16),
                                                 max(3.4 * nrows + 1.0, 5.5)), squeeze=False)
    cmap = plt.get_cmap("tab10")
    width = 0.8 / max(len(series), 1)
    drew = False
    row = 0
    for facet in facets:
        for ptitle, getter, what in panels_spec:
            ax = axes[row][0]
            row += 1
            for si, spairs in enumerate(series):
                color = cmap(si % 10)
                label = grid.combo_label(spairs, short=True) if spairs else None
                labelled = False
                for xi, xv in enumerate(xs):
                    pairs = facet + spairs + ([(x_key, xv)] if x_key else [])
                    cells = grid.where(pairs)
                    pos = xi - 0.4 + width * (si + 0.5)
                    if by_cell is not None:
                        vals = [v for c in cells for rec in by_cell.get(full.cells.index(c), [])
                                for v in _trial_values(rec, what)]
                        if not vals:
                            continue
                        bp = ax.boxplot([vals], positions=[pos], widths=width * 0.8, whis=(5, 95),
                                        patch_artist=True, showmeans=True, manage_ticks=False,
                                        flierprops=dict(markersize=2.5, markeredgecolor=color),
                                        meanprops=dict(marker="D", markersize=4, markerfacecolor="white",
                                                       markeredgecolor="black"))
                        for box in bp["boxes"]:
                            box.set_facecolor(color)
                            box.set_alpha(0.55)
                        for med in bp["medians"]:
                            med.set_color("black")
                        if not labelled:
                            ax.plot([], [], color=color, linewidth=6, alpha=0.55, label=label)
                            labelled = True
                        total = sum(len((_trial_metrics(rec).get("faults") or [])) for c in cells
                                    for rec in by_cell.get(full.cells.index(c), []))
                        if what in ("delay", "recovery") and total:
                            ax.annotate(f"{len(vals)}/{total}", xy=(pos, 1.0), xycoords=("data", "axes fraction"),
                                        xytext=(0, 2), textcoords="offset points", ha="center",
                                        va="bottom", fontsize=6.5, color=color)
                        drew = True
                        continue
                    for c in cells:
                        s = getter(c) or {}
                        p50, p95, mx, mean = (io.num(s.get(k)) for k in ("p50", "p95", "max", "mean"))
                        if not any(math.isfinite(v) for v in (p50, p95, mx, mean)):
                            continue
                        if math.isfinite(p50) and math.isfinite(p95):
                            ax.plot([pos, pos], [p50, p95], color=color, linewidth=7, alpha=0.55,
                                    solid_capstyle="butt", label=None if labelled else label)
                            labelled = True
                        if math.isfinite(p95) and math.isfinite(mx):
                            ax.plot([pos, pos], [p95, mx], color=color, linewidth=1.2)
                            ax.plot([pos - width * 0.2, pos + width * 0.2], [mx, mx], color=color, linewidth=1.2)
                        if math.isfinite(p50):
                            ax.plot([pos - width * 0.35, pos + width * 0.35], [p50, p50], color="black", linewidth=1.6)
                        if math.isfinite(mean):
                            ax.scatter([pos], [mean], marker="D", s=18, facecolor="white", edgecolor="black", zorder=5)
                        if not labelled:
                            ax.scatter([], [], color=color, label=label)
                            labelled = True
                        note = s.get("_note")
                        if note:
                            ax.annotate(note, xy=(pos, 1.0), xycoords=("data", "axes fraction"),
                                        xytext=(0, 2), textcoords="offset points", ha="center",
                                        va="bottom", fontsize=6.5, color=color)
                        drew = True
            ax.set_xticks(range(len(xs)))
            ax.set_xticklabels([_tick(grid.label(x_key, v)) if x_key else "all" for v in xs], fontsize=8)
            ax.set_xlim(-0.5, len(xs) - 0.5)
            if x_key:
                ax.set_xlabel(io.key_label(x_key))
            ax.set_ylabel(ylabel)
            if logy:
                ax.set_yscale("log")
                io.nice_log_ticks(ax, "y")
            else:  # step counts: show 0 and at least one step of range
                lo_y, hi_y = ax.get_ylim()
                ax.set_ylim(min(lo_y, -0.5), max(hi_y, 1.5))
            t = ptitle + (f" — {grid.combo_label(facet)}" if facet else "")
            ax.set_title(t, fontsize=10, pad=14)
            handles, labels = ax.get_legend_handles_labels()
            if by_cell is None:
                handles += [plt.Line2D([], [], color="0.5", linewidth=7, alpha=0.55),
                            plt.Line2D([], [], color="0.5", linewidth=1.2),
                            plt.Line2D([], [], color="black", linewidth=1.6),
                            plt.Line2D([], [], marker="D", color="black", markerfacecolor="white", linestyle="none")]
                labels += ["p50–p95", "p95–max", "median (p50)", "mean"]
            else:
                handles += [plt.Line2D([], [], marker="D", color="black", markerfacecolor="white", linestyle="none")]
                labels += ["mean (box: quartiles, whiskers 5–95%)"]
            if row == 1:
                ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7.5,
                          borderaxespad=0)
    if not drew:
        io.pyplot().close(fig)
        return None
    where = f"\ncells with {grid.combo_label(fixed)}" if fixed else ""
    fig.suptitle(f"{title} — {grid.summary.get('_name', '')}" + (
        "" if by_cell is None else " (from the per-trial records)") + where)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    path = io.save(fig, out_dir, fname)
    if fixed:
        caption += f" Only the cells with {grid.combo_label(fixed)} have these numbers."
    return io.Figure(path, title, caption + (
        " Boxes from the per-trial records (quartiles, whiskers 5–95%, diamond the mean)."
        if by_cell is not None else
        " From the per-cell summary: thick bar p50–p95, thin line up to the maximum, black tick the "
        "median, diamond the mean."))


def plot_delays(grid, out_dir, name, by_cell):
    def getter(c):
        s = dict(io.dig(c, "detection", "delay_steps") or {})
        det, faults = io.dig(c, "detection", "detected"), io.dig(c, "detection", "faults")
        if io.finite(det) and io.finite(faults):
            s["_note"] = f"{int(det)}/{int(faults)}"
        return s
    if not any(io.finite(io.dig(c, "detection", "delay_steps", "p50")) or
               io.finite(io.dig(c, "detection", "delay_steps", "mean")) for c in grid.cells):
        return None
    return _distribution_figure(
        grid, out_dir, f"detection_delay_{name}.png", "Detection delay per cell",
        "detection delay (steps)", [("Detection delay of detected faults", getter, "delay")], by_cell,
        "Steps from a fault's start to the first declaration on a link it corrupts (0 = the first "
        "corrupted message is caught), over the detected faults only; the numbers at the top are "
        "detected/faults per cell. Cells without post-verification have no delays.")


def plot_recovery(grid, out_dir, name, by_cell):
    def getter(c):
        s = dict(c.get("recovery_steps") or {})
        rec, faults = s.get("recovered"), io.dig(c, "detection", "faults")
        if io.finite(rec) and io.finite(faults):
            s["_note"] = f"{int(rec)}/{int(faults)}"
        return s
    if not any(io.finite(io.dig(c, "recovery_steps", "p50")) or io.finite(io.dig(c, "recovery_steps", "mean"))
               for c in grid.cells):
        return None
    return _distribution_figure(
        grid, out_dir, f"recovery_{name}.png", "Recovery steps per cell",
        "recovery (steps)", [("Steps from a fault's start back into the tolerance band", getter, "recovery")],
        by_cell,
        "Steps from a fault's start until the formation error is back within the tolerance band "
        "(0: it never left), over the faults that recovered at all; the numbers at the top are "
        "recovered/faults per cell — the rest never recovered and are not in the distribution.")


def plot_formation(grid, out_dir, name, by_cell):
    if not any(io.finite(io.dig(c, "formation_error", "peak", "p50")) for c in grid.cells):
        return None
    return _distribution_figure(
        grid, out_dir, f"formation_error_{name}.png", "Formation error per cell", "formation error (L)",
        [("Peak formation error after convergence", lambda c: io.dig(c, "formation_error", "peak"), "peak"),
         ("RMS formation error after the settling window", lambda c: io.dig(c, "formation_error", "rms"), "rms")],
        by_cell,
        "Per trial, the largest formation error from the converged step on (top; trials that never "
        "converge have none) and the RMS formation error over steps [settle_within, steps) (bottom).",
        logy=True)


# ---------------------------------------------------------------------------------------------
# Solve times


def _exact_times(recs, layer):
    """Solve-time samples of one layer from trial records, if they carry them."""
    out = []
    for rec in recs:
        for path in (("solve_time_us", layer), ("solver", layer, "times_us"), ("solver", layer, "solve_time_us")):
            v = io.dig(rec, *path)
            if isinstance(v, list):
                out += [x for x in v if io.finite(x)]
                break
    return out


def _tail_forward(q):
    return -np.log10(np.clip(1.0 - np.asarray(q, dtype=float), 1e-6, None))


def _tail_inverse(y):
    return 1.0 - 10.0 ** (-np.asarray(y, dtype=float))


def plot_solve_cdf(grid, out_dir, name, by_cell):
    plt = io.pyplot()
    cells = grid.cells
    if not any(io.finite(io.dig(c, "solve_time_us", "upper", "p50")) for c in cells):
        return None
    color_key = NP if NP in grid.swept else ("algorithm" if "algorithm" in grid.swept else grid.primary())
    color_vals = grid.values[color_key] if color_key else [None]
    cmap = plt.get_cmap("viridis" if color_key and grid.numeric(color_key) else "tab10")
    exact = by_cell is not None and any(_exact_times(r, "upper") for r in by_cell.values())
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.8))
    for ax, layer in zip(axes, ("upper", "lower")):
        for vi, v in enumerate(color_vals):
            color = cmap(0.9 * vi / max(len(color_vals) - 1, 1)) if cmap.name == "viridis" else cmap(vi % 10)
            sub = grid.where([(color_key, v)]) if color_key else cells
            label = grid.label(color_key, v) if color_key else "all cells"
            if exact:
                samples = np.sort([x for c in sub for x in _exact_times(by_cell.get(cells.index(c), []), layer)])
                if samples.size:
                    # Plotting positions (i − ½)/n keep the largest sample off F = 1.
                    q = (np.arange(1, samples.size + 1) - 0.5) / samples.size
                    ax.step(samples, q, where="post", color=color, linewidth=1.5,
                            label=f"{label} ({samples.size} solves)")
                continue
            first = True
            for c in sub:
                s = io.dig(c, "solve_time_us", layer) or {}
                count = io.num(s.get("count"))
                qmax = 1.0 - 0.5 / count if math.isfinite(count) and count >= 1 else 0.999
                pts = [(io.num(s.get(k)), q) for k, q in (("p50", 0.5), ("p95", 0.95), ("p99", 0.99), ("max", qmax))]
                pts = [(x, q) for x, q in pts if math.isfinite(x) and x > 0]
                if not pts:
                    continue
                ax.plot([p[0] for p in pts], [p[1] for p in pts], color=color, marker="o", markersize=3.5,
                        linewidth=1.0, alpha=0.75 if len(sub) > 1 else 1.0, label=label if first else None)
                first = False
        ax.set_xscale("log")
        ax.set_yscale("function", functions=(_tail_forward, _tail_inverse))
        ticks = [0.5, 0.9, 0.95, 0.99, 0.999]
        if exact:
            ticks = [0.1, 0.25] + ticks
        ax.set_yticks(ticks)
        ax.set_yticklabels([f"{t:g}" for t in ticks])
        ax.set_ylim(0.0 if exact else 0.4, 0.9995)
        io.nice_log_ticks(ax, "x")
        ax.set_xlabel(f"{layer}-layer solve time (µs, log scale)")
        ax.set_ylabel("fraction of solves ≤ time (tail-stretched scale)")
        ax.set_title(f"{layer.capitalize()} layer")
        ax.legend(title=io.key_label(color_key) if color_key else None, fontsize=7.5, title_fontsize=8,
                  loc="upper left")
    how = ("exact, from every solve in the per-trial records" if exact else
           "approximate: each line is one cell through its p50, p95, p99 and maximum (the maximum drawn "
           "at F = 1 − 1/(2·count)); below p50 the summary says nothing")
    fig.suptitle(f"Solve-time CDF per layer — {name} ({'exact, from the trials' if exact else 'approximate, from per-cell percentiles'})")
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    path = io.save(fig, out_dir, f"solve_time_cdf_{name}.png")
    return io.Figure(path, f"Solve-time CDF per layer — {name}",
                     f"Cumulative distribution of the wall time of one solve (µs, log scale), upper layer "
                     f"(DMPC, left) and lower layer (MPC, right), coloured by {color_key or 'cell'}; {how}. "
                     f"The vertical scale stretches the tail (−log₁₀(1 − F)) so that p95 and p99 stay "
                     f"apart. Times are measured on the sweep's threads and depend on the machine and its load.")


def plot_solve_vs_horizon(grid, out_dir, name):
    plt = io.pyplot()
    if NP not in grid.swept or not grid.numeric(NP):
        return None
    # Solve time depends on the problem size, hardly on faults or σ: series over the keys that
    # change the problem (algorithm, N_c, the lower horizon), everything else pooled.
    series_keys = [k for k in grid.swept if k in ("algorithm", "horizon.nc", "lower.np", "lower.nc")]
    facet_keys = [k for k in grid.swept if k != NP and k not in series_keys]
    series = grid.combos(series_keys) if series_keys else [[]]
    nps = grid.values[NP]
    cmap = plt.get_cmap("tab10")
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.5))
    notes = []
    slopes = {}  # series index → {layer: exponent}
    handles = {}
    for ax, layer in zip(axes, ("upper", "lower")):
        for si, spairs in enumerate(series):
            color = cmap(si % 10)
            xs, p50, lo, hi, p99 = [], [], [], [], []
            for n in nps:
                cells = grid.where(spairs + [(NP, n)])
                # Percentiles of pooled cells cannot be combined exactly: the count-weighted mean
                # of the cells' p50/p95/p99 is shown (exact when one cell per point).
                stats = [io.dig(c, "solve_time_us", layer) or {} for c in cells]
                w = [io.num(s.get("count")) if io.finite(s.get("count")) else 1.0 for s in stats]

                def avg(key):
                    vals = [(io.num(s.get(key)), wi) for s, wi in zip(stats, w) if io.finite(s.get(key))]
                    return sum(v * wi for v, wi in vals) / sum(wi for _, wi in vals) if vals else math.nan
                m, a95, a99 = avg("p50"), avg("p95"), avg("p99")
                if math.isfinite(m):
                    xs.append(n)
                    p50.append(m)
                    lo.append(0)
                    hi.append(max(a95 - m, 0) if math.isfinite(a95) else 0)
                    p99.append(a99)
            if not xs:
                continue
            label = grid.combo_label(spairs, short=True) if spairs else "all cells"
            if len(xs) >= 2 and all(x > 0 for x in xs) and all(v > 0 for v in p50):
                k = np.polyfit(np.log(xs), np.log(p50), 1)[0]
                slopes.setdefault(si, {})[layer] = k
                notes.append(f"{layer} layer{', ' + label if spairs else ''}: p50 grows as N_p^{k:.2f}")
            # Series side by side: a small multiplicative shift on the log axis.
            shift = 1.0 + 0.025 * (si - (len(series) - 1) / 2)
            xs_shifted = [x * shift for x in xs]
            handles[si] = ax.errorbar(xs_shifted, p50, yerr=[lo, hi], color=color, marker="o", capsize=3,
                                      linewidth=1.5)
            ax.scatter(xs_shifted, p99, marker="^", facecolor="none", edgecolor=color, s=30)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks(nps)
        ax.set_xticklabels([io.fmt(n) for n in nps])
        ax.minorticks_off()
        io.nice_log_ticks(ax, "y")
        ax.set_xlabel("prediction horizon N_p (steps, log scale)")
        ax.set_ylabel(f"{layer}-layer solve time (µs, log scale)")
        ax.set_title(f"{layer.capitalize()} layer")
    # One legend for both panels (same colours), with the fitted exponent of each layer.
    legend_handles, legend_labels = [], []
    for si, spairs in enumerate(series):
        if si not in handles:
            continue
        label = grid.combo_label(spairs, short=True) if spairs else "all cells"
        k = slopes.get(si, {})
        if k:
            label += " (p50 ∝ N_p^" + ", ".join(f"{v:.2f} {layer}" for layer, v in k.items()) + ")"
        legend_handles.append(handles[si])
        legend_labels.append(label)
    legend_handles.append(plt.Line2D([], [], marker="^", color="0.3", markerfacecolor="none", linestyle="none"))
    legend_labels.append("p99 (dot: p50, bar up to p95)")
    fig.legend(legend_handles, legend_labels, loc="upper center", bbox_to_anchor=(0.5, 0.02),
               ncol=2 if len(legend_labels) > 4 else len(legend_labels), fontsize=8)
    pooled = f"; pooled over {', '.join(facet_keys)} (count-weighted mean of cell percentiles)" if facet_keys else ""
    fig.suptitle(f"Solve time against the prediction horizon — {name}")
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    path = io.save(fig, out_dir, f"solve_time_vs_horizon_{name}.png")
    return io.Figure(path, f"Solve time against N_p — {name}",
                     f"Median solve time per layer (dot; bar up to p95, triangle p99) against the prediction "
                     f"horizon N_p on log–log axes, with the fitted power of N_p{pooled}. "
                     + ("; ".join(notes) + "." if notes else ""))


# ---------------------------------------------------------------------------------------------


def sweep_name(summary, path):
    for candidate in (io.dig(summary, "sweep", "name"),):
        if isinstance(candidate, str) and candidate:
            return io.safe_name(candidate)
    base = os.path.basename(path)
    for suffix in (".json", "_summary", ".summary", "-summary"):
        if base.endswith(suffix):
            base = base[: -len(suffix)]
    return io.safe_name(base or "sweep")


def plot_sweep(summary, out_dir, name=None, trials=None, heatmaps=None, split=False):
    """Writes every figure the sweep supports; returns the list of io.Figure."""
    name = name or sweep_name(summary, summary.get("_path", "sweep"))
    summary["_name"] = name
    grid = Grid(summary)
    for pair in heatmaps or []:
        unknown = [k for k in pair if k not in grid.keys]
        if unknown:
            raise io.InputError(f"{summary['_path']}: --heatmap {','.join(pair)}: {', '.join(unknown)} "
                                f"not a grid key (grid keys: {', '.join(grid.keys)})")
    by_cell = _trial_index(grid, trials) if trials else None
    if trials and not by_cell:
        io.warn(f"{summary['_path']}: no trial record names a cell of this summary; ignoring --trials")
        by_cell = None
    figures = []
    for f in [plot_roc(grid, out_dir, name)]:
        if f:
            figures.append(f)
    if grid.swept:
        figures += plot_success(grid, out_dir, name, heatmaps, split)
    for f in (plot_delays(grid, out_dir, name, by_cell), plot_recovery(grid, out_dir, name, by_cell),
              plot_formation(grid, out_dir, name, by_cell), plot_solve_cdf(grid, out_dir, name, by_cell),
              plot_solve_vs_horizon(grid, out_dir, name)):
        if f:
            figures.append(f)
    return figures


def parse_heatmaps(specs):
    if not specs:
        return None
    out = []
    for s in specs:
        parts = [p.strip() for p in s.split(",")]
        if len(parts) != 2 or not all(parts):
            raise io.InputError(f"--heatmap {s!r}: expected two grid keys as X,Y")
        out.append(tuple(parts))
    return out


def main():
    parser = io.make_parser(__doc__.split("\n")[0], __doc__.split("\n", 1)[1])
    parser.add_argument("summary", metavar="SUMMARY.json", help="a usvdmpc.summary/1 file")
    parser.add_argument("--out-dir", required=True, help="directory for the PNG files (created)")
    parser.add_argument("--trials", metavar="TRIALS.jsonl",
                        help="per-trial records of the same sweep (usvdmpc sweep --trials-out)")
    parser.add_argument("--name", help="name used in file names (default: from the summary's file name)")
    parser.add_argument("--heatmap", action="append", metavar="X,Y",
                        help="draw the success heat map over grid keys X and Y (repeatable; default: "
                             "every pair of swept keys)")
    parser.add_argument("--split", action="store_true",
                        help="heat maps: one panel per value of the other swept keys instead of pooling")
    args = parser.parse_args()
    summary = io.load_summary(args.summary)
    trials = io.load_trials(args.trials) if args.trials else None
    heatmaps = parse_heatmaps(args.heatmap)
    io.ensure_dir(args.out_dir)
    for figure in plot_sweep(summary, args.out_dir, args.name and io.safe_name(args.name), trials,
                             heatmaps, args.split):
        print(figure.path)
    return 0


if __name__ == "__main__":
    io.run_main(main)
