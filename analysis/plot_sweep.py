#!/usr/bin/python3
"""Figures from a Monte Carlo sweep summary (usvdmpc.summary/2, from `usvdmpc sweep`).

Writes into --out-dir (NAME = --name, default the sweep's name), each only when the sweep has
what it needs; a figure with more panels than fit on a page continues in NAME_2.png, ...:
  roc_NAME.png                     the summary's `roc` as it stands: one curve per entry (detector
                                   and combination of the other params), AUC in the legend, the
                                   operating point at <= 1% false alarms starred, <= 5% ringed,
                                   Wilson 95% intervals on both rates
  detection_NAME.png               per threshold of each ROC curve (or per cell): detection (a
                                   declaration while the fault is active) beside late detection
                                   (only once it stopped, never a detection) and false alarms
  outcomes_NAME.png                every cell as a row: success, isolated, excursions,
                                   unrecovered, detection, late detection, false alarms
  success_heatmap_NAME_X_Y.png     success rate over swept keys X and Y, one panel per
                                   combination of every other key that varies (never pooled)
  success_rate_NAME_X.png          success and isolation rates against the single swept key X
  detection_delay_NAME.png         detection-delay distribution per cell
  recovery_NAME.png                recovery steps and steps out of band per cell
  formation_error_NAME.png         peak and RMS formation-error distribution per cell
  solve_time_cdf_NAME.png          solve-time CDF per layer (wall) and CPU time per step
                                   (approximate: from the per-cell percentiles)
  solve_time_vs_horizon_NAME.png   wall time per solve against N_p per layer (horizon.np swept)

Distributions come from the per-cell mean/p50/p95/max of the summary, or from the per-trial
records when --trials TRIALS.jsonl (from `usvdmpc sweep --trials-out`) is given. The cells'
mergeable `state` is not read.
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
THRESHOLD_KEYS = ("pv.sigma", "pv.cusum.threshold", "pv.window.threshold")
MAX_SERIES = 6
PANELS_PER_PAGE = 6      # heat maps, detection panels
CURVES_PER_PAGE = 6      # ROC curves on one axes
ROWS_PER_PAGE = 32       # outcome rows
DIST_PANELS_PER_PAGE = 4


# ---------------------------------------------------------------------------------------------
# The grid


class Grid:
    """The keys of a summary's cells, their values in a sensible order, and cell look-up.

    `grid` in the sweep may be one object or a list of them (sub-grids); cell params hold the
    union of every sub-grid's keys, with the base value where a cell's own sub-grid does not set
    a key. `set_by(cell, key)` says whether the cell's sub-grid sets it."""

    def __init__(self, summary, cells=None):
        self.summary = summary
        self.cells = summary["cells"] if cells is None else cells
        grid = io.dig(summary, "sweep", "grid")
        subgrids = grid if isinstance(grid, list) else [grid] if isinstance(grid, dict) else []
        subgrids = [g for g in subgrids if isinstance(g, dict)]
        keys = []
        for g in subgrids:
            for k in g:
                if k not in keys and any(k in c["params"] for c in self.cells):
                    keys.append(k)
        for c in self.cells:
            for k in c["params"]:
                if k not in keys:
                    keys.append(k)
        self.keys = keys
        # Which sub-grid each cell belongs to: sub-grid i's product of value counts, in order.
        self._subgrid = {}
        all_cells = summary["cells"]
        sizes = []
        for g in subgrids:
            n = 1
            for v in g.values():
                n *= len(v) if isinstance(v, list) else 1
            sizes.append(n)
        self._subgrid_index = {}
        self.subgrid_count = len(subgrids) if isinstance(grid, list) else 1
        if subgrids and sum(sizes) == len(all_cells):
            at = 0
            for gi, n in enumerate(sizes):
                for j in range(at, at + n):
                    self._subgrid[j] = subgrids[gi]
                    self._subgrid_index[j] = gi
                at += n
        order = {}
        for g in subgrids:
            for k, vals in g.items():
                if isinstance(vals, list):
                    for v in vals:
                        order.setdefault(k, [])
                        if io.hashable(v) not in order[k]:
                            order[k].append(io.hashable(v))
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
            elif k in order:
                vals.sort(key=lambda v: order[k].index(io.hashable(v)) if io.hashable(v) in order[k] else 99)
            self.values[k] = vals
        self.swept = [k for k in keys if len(self.values[k]) > 1]

    def subset(self, cells):
        """The same grid over some of its cells (keys constant over them are no longer swept)."""
        return Grid(self.summary, cells)

    def set_by(self, cell, key):
        """True when the cell's own sub-grid sets key (None: unknown)."""
        g = self._subgrid.get(cell.get("_index"))
        if g is None:
            return None
        return key in g

    def partitions(self, cells):
        """[(title, cells)]: one part per sub-grid of a list of grids (each with its own swept
        keys), else one part with every cell."""
        if self.subgrid_count < 2 or not self._subgrid_index:
            return [("", list(cells))]
        parts = {}
        for c in cells:
            parts.setdefault(self._subgrid_index.get(c.get("_index"), -1), []).append(c)
        return [(f"grid[{i}]" if i >= 0 else "", parts[i]) for i in sorted(parts)]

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

    def where(self, pairs, cells=None):
        return [c for c in (self.cells if cells is None else cells)
                if all(io.hashable(c["params"].get(k)) == io.hashable(v) for k, v in pairs)]

    def varying(self, cells, exclude=()):
        """The keys (in grid order) that take more than one value over cells."""
        out = []
        for k in self.keys:
            if k in exclude:
                continue
            if len({io.hashable(c["params"].get(k)) for c in cells}) > 1:
                out.append(k)
        return out

    def groups(self, cells, keys):
        """[(pairs, cells)] for the combinations of keys' values that occur among cells, in the
        grid's value order (never an empty group)."""
        if not keys:
            return [([], list(cells))] if cells else []
        out = []
        for combo in itertools.product(*(self.values[k] for k in keys)):
            pairs = list(zip(keys, combo))
            sub = self.where(pairs, cells)
            if sub:
                out.append((pairs, sub))
        return out

    def primary(self, keys=None):
        """The key for the x axis of per-cell plots."""
        keys = self.swept if keys is None else keys
        for k in THRESHOLD_KEYS + (NP,):
            if k in keys:
                return k
        numeric = [k for k in keys if self.numeric(k)]
        if numeric:
            return max(numeric, key=lambda k: len(self.values[k]))
        return keys[0] if keys else None

    def split(self, exclude, keys=None):
        """Series keys (colours, product ≤ MAX_SERIES) and panel keys for the swept keys not in
        exclude; algorithm first, then keys with fewer values."""
        rest = [k for k in (self.swept if keys is None else keys) if k not in exclude]
        rest.sort(key=lambda k: (k not in ("algorithm", "pv.detector"), len(self.values[k])))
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

    def cell_label(self, cell, keys=None, short=True):
        """The cell's values of the keys that vary in the sweep ('cell 3: σ=0.5, no fault')."""
        keys = self.swept if keys is None else keys
        parts = []
        for k in keys:
            v = cell["params"].get(k)
            text = self.label(k, v) if isinstance(v, str) else f"{_short_key(k)}={self.label(k, v)}"
            if self.set_by(cell, k) is False:
                text += " (base)"
            parts.append(text)
        return f"cell {cell.get('_index', '?')}" + (": " + ", ".join(parts) if parts else "")


def _short_key(key):
    return {"pv.sigma": "σ", "horizon.np": "N_p", "horizon.nc": "N_c", "pv.cusum.threshold": "h_cusum",
            "pv.window.threshold": "h_window", "pv.detector": "detector"}.get(key, key.split(".")[-1])


def pages(items, per_page):
    items = list(items)
    return [items[i:i + per_page] for i in range(0, len(items), per_page)] or [[]]


def page_file(base, page, count):
    """base.png, then base_2.png, ... for the pages after the first."""
    return f"{base}.png" if page == 0 else f"{base}_{page + 1}.png"


def page_note(page, count):
    return f" (page {page + 1} of {count})" if count > 1 else ""


# ---------------------------------------------------------------------------------------------
# Rates: the cells' own counts and Wilson intervals (never averaged across cells)


def rate_of(count, n):
    """(rate, (lo, hi)) from counts, (None, None) when n is 0 or a count is null."""
    if not io.finite(count) or not io.finite(n) or n <= 0:
        return None, None
    return count / n, io.wilson(count, n)


def cell_rates(c):
    """Every per-cell rate the figures and tables show, each (rate, ci, count, n)."""
    n = c.get("trials") or 0
    det = c.get("detection") or {}
    ex = c.get("excursions") or {}
    out = {}

    def given(block, count_key="count"):
        if not isinstance(block, dict):
            return (None, None, None, None)
        return (block.get("rate"), block.get("ci95"), block.get(count_key), None)
    out["success"] = given(c.get("success"))[:3] + (n,)
    out["isolated"] = given(c.get("isolated"))[:3] + (n,)
    pv_faults = det.get("faults") if io.finite(det.get("rate")) else None
    out["detection"] = (det.get("rate"), det.get("ci95"), det.get("detected"), pv_faults)
    late = det.get("late") or {}
    out["late"] = (late.get("rate"), late.get("ci95"), late.get("count"), pv_faults)
    out["false_alarm"] = (det.get("false_alarm_rate"), det.get("false_alarm_ci95"),
                          det.get("false_alarm_trials"), n if io.finite(det.get("false_alarm_rate")) else None)
    for key, count in (("excursion", ex.get("trials")), ("unrecovered", ex.get("unrecovered_trials"))):
        r, ci = rate_of(count, n)
        out[key] = (r, ci, count, n)
    return out


def pool(cells):
    """Success over all trials of cells (summed counts, one Wilson interval), for one-line
    overviews; detection is never pooled here (its rates depend on the threshold)."""
    k = sum(int(io.dig(c, "success", "count") or 0) for c in cells)
    n = sum(int(c.get("trials") or 0) for c in cells)
    r, ci = rate_of(k, n)
    return {"trials": n, "success": k, "success_rate": r, "success_ci": ci, "cells": len(cells)}


def _err(rate, ci):
    if rate is None or ci is None or ci[0] is None or ci[1] is None:
        return [[0], [0]]
    return [[max(rate - ci[0], 0)], [max(ci[1] - rate, 0)]]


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


# ---------------------------------------------------------------------------------------------
# ROC: the summary's curves as they stand


def curve_labels(grid, curves):
    """A short label per ROC curve: its detector and threshold key, and the params in which it
    differs from the other curves (threshold keys and the detector itself left out)."""
    skip = {"pv.detector"} | {c["threshold_key"] for c in curves} | set(THRESHOLD_KEYS)
    keys = []
    for c in curves:
        for k in c["params"]:
            if k not in keys and k not in skip:
                keys.append(k)
    missing = object()
    differing = [k for k in keys if len({io.hashable(c["params"].get(k, missing)) if k in c["params"]
                                         else "<none>" for c in curves}) > 1]
    out = []
    for c in curves:
        text = f"{c['detector']} over {_short_key(c['threshold_key'])}"
        parts = [grid.label(k, c["params"][k]) if isinstance(c["params"][k], str)
                 else f"{_short_key(k)}={grid.label(k, c['params'][k])}"
                 for k in differing if k in c["params"]]
        if parts:
            text += " — " + ", ".join(parts)
        out.append(text)
    return out


def _point_of(curve, op):
    if not isinstance(op, dict):
        return None
    for p in curve["points"]:
        if p.get("cell") == op.get("cell"):
            return p
    return None


def plot_roc(grid, out_dir, name):
    plt = io.pyplot()
    curves = [c for c in grid.summary.get("roc") or [] if c.get("points")]
    if not curves:
        return []
    labels = curve_labels(grid, curves)
    chunks = pages(list(zip(curves, labels)), CURVES_PER_PAGE)
    figures = []
    cmap = plt.get_cmap("tab10")
    for page, chunk in enumerate(chunks):
        fig, ax = plt.subplots(figsize=(10.5, 7.2))
        starred = []
        for i, (curve, label) in enumerate(chunk):
            color = cmap(i % 10)
            pts = [p for p in curve["points"] if io.finite(p.get("detection_rate")) and
                   io.finite(p.get("false_alarm_rate"))]
            if not pts:
                continue
            pts.sort(key=lambda p: (p["false_alarm_rate"], p["detection_rate"]))
            xs = [p["false_alarm_rate"] for p in pts]
            ys = [p["detection_rate"] for p in pts]
            xerr = np.hstack([_err(p["false_alarm_rate"], p.get("false_alarm_ci95")) for p in pts])
            yerr = np.hstack([_err(p["detection_rate"], p.get("detection_ci95")) for p in pts])
            auc = curve.get("auc")
            ax.errorbar(xs, ys, xerr=xerr, yerr=yerr, color=color, marker="o", markersize=5,
                        linewidth=1.5, capsize=3, elinewidth=0.9, alpha=0.95,
                        label=f"{label}; AUC {io.fmt(auc, 3) if io.finite(auc) else '—'}")
            # Thresholds beside their points (those on the same rates share one label).
            at = {}
            for p in pts:
                at.setdefault((round(p["false_alarm_rate"], 6), round(p["detection_rate"], 6)),
                              []).append(io.fmt(p["threshold"]))
            for (x, y), ths in at.items():
                ax.annotate(", ".join(ths), xy=(x, y), xytext=(6, -4 - 9 * (i % 3)),
                            textcoords="offset points", fontsize=7, color=color)
            ops = curve.get("operating_points") or {}
            p1 = _point_of(curve, ops.get("fa_le_1pct"))
            p5 = _point_of(curve, ops.get("fa_le_5pct"))
            if p1 is not None:
                ax.scatter([p1["false_alarm_rate"]], [p1["detection_rate"]], marker="*", s=260,
                           facecolor=color, edgecolor="black", linewidth=0.9, zorder=6)
                starred.append(f"{label}: {_short_key(curve['threshold_key'])} = {io.fmt(p1['threshold'])}")
            if p5 is not None and (p1 is None or p5.get("cell") != p1.get("cell")):
                ax.scatter([p5["false_alarm_rate"]], [p5["detection_rate"]], marker="o", s=200,
                           facecolor="none", edgecolor=color, linewidth=1.8, zorder=6)
        ax.plot([0, 1], [0, 1], color="0.6", linestyle=":", linewidth=1.0, label="chance")
        ax.scatter([], [], marker="*", s=160, facecolor="0.6", edgecolor="black",
                   label="operating point, false alarms ≤ 1% (point estimate)")
        ax.scatter([], [], marker="o", s=120, facecolor="none", edgecolor="0.4", linewidth=1.8,
                   label="operating point, ≤ 5% (where it differs)")
        ax.axvline(0.01, color="0.75", linewidth=0.8, linestyle="--")
        ax.axvline(0.05, color="0.85", linewidth=0.8, linestyle="--")
        ax.set_xlim(-0.03, 1.03)
        ax.set_ylim(-0.03, 1.05)
        ax.set_xlabel("false-alarm rate (fraction of trials with a false declaration)")
        ax.set_ylabel("detection rate (fraction of faults declared while active)")
        handles, texts = ax.get_legend_handles_labels()
        extra = [j for j, t in enumerate(texts) if t == "chance" or t.startswith("operating point")]
        order = [j for j in range(len(texts)) if j not in extra] + extra
        ax.legend([handles[j] for j in order], [texts[j] for j in order], loc="upper center",
                  bbox_to_anchor=(0.5, -0.1), fontsize=7.5, ncol=1)
        sources = sorted({c.get("false_alarms_from", "?") for c, _ in chunk})
        fig.suptitle(f"ROC per detector — {name}{page_note(page, len(chunks))}")
        ax.set_title("numbers: thresholds; bars: Wilson 95% intervals; false alarms from "
                     + "; ".join(sources), fontsize=8.5)
        fig.tight_layout()
        path = io.save(fig, out_dir, page_file(f"roc_{name}", page, len(chunks)))
        facts = []
        for curve, label in chunk:
            op = (curve.get("operating_points") or {}).get("fa_le_1pct")
            text = f"ROC {label}: AUC {io.fmt(curve.get('auc'), 3)}"
            if op:
                text += (f"; at ≤ 1% false alarms {curve['threshold_key']} = {io.fmt(op['threshold'])} "
                         f"detects {io.fmt_rate(op.get('detection_rate'), op.get('detection_ci95'))}")
            else:
                text += "; no threshold with ≤ 1% false alarms"
            facts.append(text + ".")
        figures.append(io.Figure(
            path, f"ROC per detector — {name}{page_note(page, len(chunks))}",
            "The summary's ROC curves as they stand (usvdmpc.summary/2 `roc`): one curve per detector "
            "and combination of the other grid values, each point one threshold (labelled) with the "
            "detection rate of its faulty cell (per fault, declared while the fault is active) against "
            "the false-alarm rate (per trial) of its fault-free twin cell where the sweep has one "
            f"(here: {'; '.join(sources)}). Error bars are the cells' Wilson 95% intervals. The legend "
            "gives each curve's area under the trapezoids through its points from (0, 0) to (1, 1). "
            "The star marks the threshold with the highest detection at a false-alarm point estimate "
            "≤ 1%, the ring the one at ≤ 5% where it differs; with few trials their false-alarm "
            "intervals reach far above those limits.", facts=facts))
    return figures


# ---------------------------------------------------------------------------------------------
# Detection beside late detection


def _detection_entries_of_curve(curve, cells):
    out = []
    for p in sorted(curve["points"], key=lambda p: p["threshold"]):
        c = cells[p["cell"]] if isinstance(p.get("cell"), int) and p["cell"] < len(cells) else {}
        late = io.dig(c, "detection", "late") or {}
        out.append({"x": io.fmt(p["threshold"]), "cell": p.get("cell"),
                    "det": (p.get("detection_rate"), p.get("detection_ci95")),
                    "late": (p.get("late_rate"), p.get("late_ci95")),
                    "fa": (p.get("false_alarm_rate"), p.get("false_alarm_ci95")),
                    "counts": (p.get("detected"), late.get("count"), p.get("faults"))})
    return out


def _detection_entry_of_cell(grid, c, x_key):
    r = cell_rates(c)
    return {"x": grid.label(x_key, c["params"].get(x_key)) if x_key else f"cell {c['_index']}",
            "cell": c["_index"], "det": r["detection"][:2], "late": r["late"][:2],
            "fa": r["false_alarm"][:2], "counts": (r["detection"][2], r["late"][2], r["detection"][3])}


def _detection_panel(ax, entries, title, xlabel, fa_label):
    x = np.arange(len(entries))
    w = 0.27
    styles = (("det", "detection (while active)", "#1f77b4", None),
              ("late", "late detection (only after it stopped)", "#ff7f0e", None),
              ("fa", fa_label, "0.6", "//"))
    for k, (key, label, color, hatch) in enumerate(styles):
        rates = [e[key][0] if io.finite(e[key][0]) else np.nan for e in entries]
        pos = x + (k - 1) * w
        ax.bar(pos, rates, width=w, color=color, alpha=0.85, hatch=hatch, edgecolor="white",
               label=label)
        err = np.hstack([_err(e[key][0], e[key][1]) if io.finite(e[key][0]) else [[0], [0]] for e in entries])
        ok = [j for j, e in enumerate(entries) if io.finite(e[key][0])]
        if ok:
            ax.errorbar(pos[ok], [rates[j] for j in ok], yerr=err[:, ok], fmt="none", ecolor="black",
                        capsize=2.5, linewidth=0.9)
    for j, e in enumerate(entries):
        det, late, n = e["counts"]
        if io.finite(n):
            ax.text(j, 1.06, f"{io.fmt(det)} + {io.fmt(late)} late / {int(n)}", ha="center", fontsize=6.5, color="0.25")
    ax.set_xticks(x)
    ax.set_xticklabels([_tick(str(e["x"]), 14) for e in entries], fontsize=7.5,
                       rotation=0 if len(entries) <= 8 else 45, ha="center" if len(entries) <= 8 else "right")
    ax.set_ylim(0, 1.13)
    ax.set_xlim(-0.6, len(entries) - 0.4)
    ax.set_xlabel(xlabel, fontsize=8.5)
    ax.set_ylabel("rate (Wilson 95%)", fontsize=8.5)
    ax.set_title(title, fontsize=8.5)


def plot_detection(grid, out_dir, name):
    plt = io.pyplot()
    cells = grid.summary["cells"]
    panels = []  # (title, xlabel, entries, fa label)
    in_curve = set()
    curves = [c for c in grid.summary.get("roc") or [] if c.get("points")]
    for curve, label in zip(curves, curve_labels(grid, curves)):
        entries = _detection_entries_of_curve(curve, cells)
        in_curve |= {e["cell"] for e in entries}
        panels.append((label, io.key_label(curve["threshold_key"]), entries,
                       f"false alarms ({curve.get('false_alarms_from', 'same cells')})"))
    rest = [c for c in grid.cells if c["_index"] not in in_curve and io.finite(io.dig(c, "detection", "rate"))]
    if rest:
        varying = grid.varying(rest)
        x_key = grid.primary(varying)
        facet_keys = [k for k in varying if k != x_key]
        const = grid.subset(rest).constant()  # e.g. algorithm = dmpc_pv: the only one with detection
        for pairs, sub in grid.groups(rest, facet_keys):
            if x_key:
                order = [io.hashable(v) for v in grid.values[x_key]]
                sub = sorted(sub, key=lambda c: order.index(io.hashable(c["params"].get(x_key))))
            panels.append((grid.combo_label(const + pairs, short=True) if const + pairs
                           else "cells with faults and post-verification",
                           io.key_label(x_key) if x_key else "cell",
                           [_detection_entry_of_cell(grid, c, x_key) for c in sub],
                           "false alarms (same cells)"))
    if not panels:
        return []
    chunks = pages(panels, PANELS_PER_PAGE)
    figures = []
    for page, chunk in enumerate(chunks):
        cols = 1 if len(chunk) == 1 else 2
        rows = int(math.ceil(len(chunk) / cols))
        widest = max(len(p[2]) for p in chunk)
        fig, axes = plt.subplots(rows, cols, figsize=(max(7.5, 0.9 * widest + 2.5) * cols, 3.6 * rows + 1.3),
                                 squeeze=False)
        for ax, (title, xlabel, entries, fa_label) in zip(axes.flat, chunk):
            _detection_panel(ax, entries, title, xlabel, fa_label)
        for ax in axes.flat[len(chunk):]:
            ax.axis("off")
        handles, labels = axes.flat[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, bbox_to_anchor=(0.5, 0.0))
        fig.suptitle(f"Detection beside late detection — {name}{page_note(page, len(chunks))}")
        fig.tight_layout(rect=(0, 0.05, 1, 0.96))
        path = io.save(fig, out_dir, page_file(f"detection_{name}", page, len(chunks)))
        figures.append(io.Figure(
            path, f"Detection and late detection — {name}{page_note(page, len(chunks))}",
            "Per threshold of each ROC curve (or per cell with faults and post-verification): the "
            "fraction of faults declared while active (blue, the detection rate), the fraction seen only "
            "once the fault had stopped (orange, never counted as a detection: SPEC §11), and the "
            "false-alarm rate per trial (grey, hatched; from the fault-free twin cell on a ROC curve). "
            "Error bars are Wilson 95% intervals; the numbers on top are detected + late / faults."))
    return figures


# ---------------------------------------------------------------------------------------------
# Outcomes of every cell, one row each

OUTCOME_COLUMNS = (
    ("success", "success", True),
    ("isolated", "isolated", False),
    ("excursion", "excursion", False),
    ("unrecovered", "unrecovered", False),
    ("detection", "detection", True),
    ("late", "late detection", False),
    ("false_alarm", "false alarms", False),
)


def plot_outcomes(grid, out_dir, name):
    plt = io.pyplot()
    cells = grid.cells
    if len(cells) < 2:
        return []
    chunks = pages(cells, ROWS_PER_PAGE)
    figures = []
    good = plt.get_cmap("RdYlGn")
    for page, chunk in enumerate(chunks):
        rows = len(chunk)
        cols = len(OUTCOME_COLUMNS)
        fig, ax = plt.subplots(figsize=(3.2 + 1.45 * cols + 3.5, 0.36 * rows + 1.8))
        ax.set_xlim(-0.5, cols - 0.5)
        ax.set_ylim(rows - 0.5, -0.5)
        for i, c in enumerate(chunk):
            r = cell_rates(c)
            for j, (key, _, high_good) in enumerate(OUTCOME_COLUMNS):
                rate, ci, count, n = r[key]
                if io.finite(rate):
                    color = good(rate if high_good else 1 - rate)
                    text = f"{100 * rate:.0f}%"
                    if ci and io.finite(ci[0]) and io.finite(ci[1]):
                        text += f" [{100 * ci[0]:.0f}, {100 * ci[1]:.0f}]"
                else:
                    color, text = (0.93, 0.93, 0.93, 1.0), "—"
                ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, facecolor=color, edgecolor="white"))
                ax.text(j, i, text, ha="center", va="center", fontsize=6.8, color=_text_color(color))
        ax.set_xticks(range(cols))
        ax.set_xticklabels([c[1] for c in OUTCOME_COLUMNS], fontsize=8)
        ax.xaxis.tick_top()
        ax.set_yticks(range(rows))
        ax.set_yticklabels([_tick(grid.cell_label(c), 60) for c in chunk], fontsize=7)
        ax.grid(False)
        fig.suptitle(f"Outcomes per cell — {name}{page_note(page, len(chunks))}", y=0.995)
        fig.tight_layout()
        path = io.save(fig, out_dir, page_file(f"outcomes_{name}", page, len(chunks)))
        figures.append(io.Figure(
            path, f"Outcomes per cell — {name}{page_note(page, len(chunks))}",
            "One row per cell (its values of the keys that vary; '(base)': a value its own sub-grid "
            "does not set): the fraction of trials that succeed, that end with an isolated follower, "
            "that have an excursion after converging, and that end in an unrecovered excursion; the "
            "fraction of faults detected while active and detected only late; the fraction of trials "
            "with a false alarm. Wilson 95% intervals in brackets; green is good; '—' not applicable "
            "(no post-verification, no fault)."))
    return figures


# ---------------------------------------------------------------------------------------------
# Success


def _heat(ax, grid, kx, ky, cells, plt):
    present_x = {io.hashable(c["params"].get(kx)) for c in cells}
    present_y = {io.hashable(c["params"].get(ky)) for c in cells}
    xs = [v for v in grid.values[kx] if io.hashable(v) in present_x]
    ys = [v for v in grid.values[ky] if io.hashable(v) in present_y]
    rate = np.full((len(ys), len(xs)), np.nan)
    text = [["" for _ in xs] for _ in ys]
    for i, vy in enumerate(ys):
        for j, vx in enumerate(xs):
            sub = grid.where([(kx, vx), (ky, vy)], cells)
            if len(sub) != 1:
                continue  # one cell per square: the facet fixes every other varying key
            r, ci, count, n = cell_rates(sub[0])["success"]
            if io.finite(r):
                rate[i, j] = r
                text[i][j] = f"{100 * r:.0f}%"
                if ci and io.finite(ci[0]):
                    text[i][j] += f"\n[{100 * ci[0]:.0f}, {100 * ci[1]:.0f}]"
                text[i][j] += f"\nn={n}"
    cmap = plt.get_cmap("RdYlGn")
    im = ax.imshow(rate, vmin=0, vmax=1, cmap=cmap, aspect="auto", origin="lower")
    size = 8.5 if len(xs) * len(ys) <= 24 else 6.5
    for i in range(len(ys)):
        for j in range(len(xs)):
            if text[i][j]:
                ax.text(j, i, text[i][j], ha="center", va="center", fontsize=size,
                        color=_text_color(cmap(rate[i, j])))
            else:
                ax.text(j, i, "no cell", ha="center", va="center", fontsize=size, color="0.45")
    for j in range(len(xs) + 1):
        ax.axvline(j - 0.5, color="white", linewidth=1.5)
    for i in range(len(ys) + 1):
        ax.axhline(i - 0.5, color="white", linewidth=1.5)
    many = len(xs) > 6
    ax.set_xticks(range(len(xs)))
    ax.set_xticklabels([_tick(grid.label(kx, v)) for v in xs], rotation=45 if many else 0,
                       ha="right" if many else "center", fontsize=7.5)
    ax.set_yticks(range(len(ys)))
    ax.set_yticklabels([_tick(grid.label(ky, v)) for v in ys], fontsize=7.5)
    ax.set_xlabel(io.key_label(kx), fontsize=8.5)
    ax.set_ylabel(io.key_label(ky), fontsize=8.5)
    ax.grid(False)
    return im


def _orient(grid, kx, ky):
    """x: a threshold key if one of the two, else a numeric key, else the one with more values."""
    def score(k):
        return (k in THRESHOLD_KEYS, grid.numeric(k), len(grid.values[k]))
    return (kx, ky) if score(kx) >= score(ky) else (ky, kx)


def plot_success_one_key(grid, out_dir, name, k):
    plt = io.pyplot()
    fig, ax = plt.subplots(figsize=(max(8, 1.1 * len(grid.values[k]) + 3), 5.5))
    vals = grid.values[k]
    x = np.arange(len(vals))
    for off, what, color, label in ((-0.2, "success", "#4c9f70", "success"),
                                    (0.2, "isolated", "#9467bd", "isolated follower at the end")):
        rows = [cell_rates(grid.where([(k, v)])[0])[what] for v in vals]
        rates = [r[0] if io.finite(r[0]) else np.nan for r in rows]
        err = np.hstack([_err(r[0], r[1]) if io.finite(r[0]) else [[0], [0]] for r in rows])
        ax.bar(x + off, rates, width=0.38, color=color, alpha=0.85, label=label)
        ax.errorbar(x + off, rates, yerr=err, fmt="none", ecolor="black", capsize=3)
    for xi, v in zip(x, vals):
        ax.text(xi, 1.03, f"n={grid.where([(k, v)])[0].get('trials')}", ha="center", fontsize=8)
    ax.set_xticks(x)
    ax.set_xticklabels([_tick(grid.label(k, v)) for v in vals], fontsize=8)
    ax.set_ylim(0, 1.1)
    ax.set_xlabel(io.key_label(k))
    ax.set_ylabel("fraction of trials (Wilson 95% interval)")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"Success and isolation against {k} — {name}")
    path = io.save(fig, out_dir, f"success_rate_{name}_{io.safe_name(k)}.png")
    return [io.Figure(path, f"Success rate against {k} — {name}",
                      f"Fraction of trials that succeed (converged, no excursion longer than "
                      f"`recover_within`, none unrecovered, nothing diverged; SPEC §11) and fraction that end "
                      f"with a follower isolated (no healthy sender) for each value of {k}, with Wilson 95% "
                      f"intervals; an isolated fleet can look in formation, so both are shown.")]


def plot_success(grid, out_dir, name, pairs=None):
    plt = io.pyplot()
    swept = grid.swept
    if len(swept) == 1 and pairs is None:
        return plot_success_one_key(grid, out_dir, name, swept[0])
    explicit = pairs is not None
    if pairs is None:
        pairs = list(itertools.combinations(swept, 2))
    figures = []
    for kx, ky in pairs:
        if not explicit:
            kx, ky = _orient(grid, kx, ky)
        others = [k for k in swept if k not in (kx, ky)]
        panels = []
        for fixed, sub in grid.groups(grid.cells, others):
            nx = len({io.hashable(c["params"].get(kx)) for c in sub})
            ny = len({io.hashable(c["params"].get(ky)) for c in sub})
            # A panel where X or Y takes one value is no map (the pair of the other keys shows it).
            if explicit or (nx > 1 and ny > 1):
                panels.append((fixed, sub))
        if not panels:
            continue
        chunks = pages(panels, PANELS_PER_PAGE)
        base = f"success_heatmap_{name}_{io.safe_name(kx)}_{io.safe_name(ky)}"
        for page, chunk in enumerate(chunks):
            cols = min(len(chunk), 3)
            rows = int(math.ceil(len(chunk) / cols))
            w = max(5.0, 1.05 * len(grid.values[kx]) + 2.8)
            h = max(3.6, 0.7 * len(grid.values[ky]) + 2.2)
            fig, axes = plt.subplots(rows, cols, figsize=(min(w * cols + 1.2, 22), min(h * rows + 1.0, 24)),
                                     squeeze=False)
            im = None
            for a, (fixed, sub) in zip(axes.flat, chunk):
                im = _heat(a, grid, kx, ky, sub, plt)
                if fixed:
                    a.set_title(_tick(grid.combo_label(fixed, short=True), 60), fontsize=8.5)
            for a in axes.flat[len(chunk):]:
                a.axis("off")
            fig.colorbar(im, ax=axes.ravel().tolist(), label="success rate", fraction=0.04, pad=0.03)
            facet = f"one panel per {', '.join(others)}" if others else "no other key varies"
            fig.suptitle(f"Success rate over {kx} × {ky} — {name} ({facet}){page_note(page, len(chunks))}",
                         fontsize=11)
            path = io.save(fig, out_dir, page_file(base, page, len(chunks)))
            figures.append(io.Figure(
                path, f"Success rate over {kx} × {ky} — {name}{page_note(page, len(chunks))}",
                f"Each square is one cell: the fraction of its trials that succeed (SPEC §11) at one value of "
                f"{kx} (horizontal) and {ky} (vertical), with its Wilson 95% interval and trial count; "
                + (f"one panel per combination of {', '.join(others)} that the sweep has (never pooled; "
                   "panels where either axis takes one value are left out, another pair shows them)"
                   if others else "no other key varies") + ". Green is good."))
    return figures


# ---------------------------------------------------------------------------------------------
# Per-cell distributions (from percentiles, or from the trials)


def _trial_index(grid, trials, summary_path, trials_path):
    """Maps cell index → the completed trial records of that cell. A record names its cell by
    index; its params must match that cell's, and its sweep hash the summary's."""
    cells = grid.summary["cells"]
    want = io.dig(grid.summary, "meta", "sweep_hash")
    by_cell, foreign = {}, 0
    for rec in trials:
        cell = rec.get("cell")
        if want is not None and rec.get("sweep_hash") not in (None, want):
            foreign += 1
            continue
        if not isinstance(cell, int) or not 0 <= cell < len(cells) or \
                io.hashable(rec.get("params")) != io.hashable(cells[cell]["params"]):
            foreign += 1
            continue
        if io.completed(rec) is not None:
            by_cell.setdefault(cell, []).append(rec)
    if foreign == len(trials):
        raise io.InputError(f"{trials_path}: no trial record belongs to {summary_path} (sweep_hash "
                            f"{trials[0].get('sweep_hash')!r}, the summary's {want!r}; or cells differ)")
    if foreign:
        io.warn(f"{trials_path}: {foreign} trial records do not belong to {summary_path}; ignored")
    return by_cell


def _trial_values(rec, what):
    m = io.completed(rec)
    if m is None:
        return []
    faults = m.get("faults") or []
    if what == "delay":
        return [f["detection_delay"] for f in faults if io.finite(f.get("detection_delay"))]
    if what == "recovery":
        return [f["recovery_steps"] for f in faults if io.finite(f.get("recovery_steps"))]
    if what == "out_of_band":
        return [f["out_of_band_steps"] for f in faults if io.finite(f.get("out_of_band_steps"))]
    if what in ("peak", "rms", "final"):
        v = m.get(f"{what}_formation_error")
        return [v] if io.finite(v) else []
    return []


def _faults_in(recs):
    return sum(1 for rec in recs for f in (io.completed(rec) or {}).get("faults") or []
               if f.get("out_of_band_steps") is not None)


def _draw_stats(ax, s, pos, width, color, label):
    p50, p95, mx, mean = (io.num(s.get(k)) for k in ("p50", "p95", "max", "mean"))
    if not any(math.isfinite(v) for v in (p50, p95, mx, mean)):
        return False
    if math.isfinite(p50) and math.isfinite(p95):
        ax.plot([pos, pos], [p50, p95], color=color, linewidth=7, alpha=0.55, solid_capstyle="butt", label=label)
        label = None
    if math.isfinite(p95) and math.isfinite(mx):
        ax.plot([pos, pos], [p95, mx], color=color, linewidth=1.2)
        ax.plot([pos - width * 0.2, pos + width * 0.2], [mx, mx], color=color, linewidth=1.2)
    if math.isfinite(p50):
        ax.plot([pos - width * 0.35, pos + width * 0.35], [p50, p50], color="black", linewidth=1.6)
    if math.isfinite(mean):
        ax.scatter([pos], [mean], marker="D", s=18, facecolor="white", edgecolor="black", zorder=5)
    if label:
        ax.scatter([], [], color=color, label=label)
    return True


def _distribution_figure(grid, out_dir, base, title, ylabel, panels_spec, by_cell, caption, logy=False):
    """panels_spec: list of (panel title, getter(cell) → stats dict, trial 'what', note(cell))."""
    plt = io.pyplot()
    active = []
    for c in grid.cells:
        if by_cell is not None:
            has = any(_trial_values(rec, what) for rec in by_cell.get(c["_index"], [])
                      for _, _, what, _ in panels_spec)
        else:
            has = any(any(io.finite((getter(c) or {}).get(k)) for k in ("p50", "p95", "max", "mean"))
                      for _, getter, _, _ in panels_spec)
        if has:
            active.append(c)
    if not active:
        return []
    # Each sub-grid of a list of grids apart (its own x key and series), then its facets.
    rows_all = []
    for part_title, part_cells in grid.partitions(active):
        sub = grid.subset(part_cells)
        x_key = sub.primary()
        series_keys, facet_keys = sub.split([x_key] if x_key else [])
        if part_title:
            own = [(k, v) for k, v in sub.constant() if grid.set_by(part_cells[0], k)]
            if own:
                part_title += f" ({sub.combo_label(own, short=True)})"
        layout = (sub, x_key, sub.combos(series_keys) if series_keys else [[]],
                  sub.values[x_key] if x_key else [None], part_title)
        for facet in sub.groups(part_cells, facet_keys):
            for spec in panels_spec:
                rows_all.append((layout, facet, spec))
    fixed = grid.subset(active).constant()
    chunks = pages(rows_all, DIST_PANELS_PER_PAGE)
    cmap = plt.get_cmap("tab10")
    figures = []
    for page, chunk in enumerate(chunks):
        nrows = len(chunk)
        widest = max(len(r[0][3]) * max(len(r[0][2]), 1) for r in chunk)
        fig, axes = plt.subplots(nrows, 1, figsize=(min(max(10, 0.8 * widest + 4), 20), 3.3 * nrows + 1.2),
                                 squeeze=False)
        for row, ((sub, x_key, series, xs, part_title), (pairs_f, facet_cells),
                  (ptitle, getter, what, note)) in enumerate(chunk):
            width = 0.8 / max(len(series), 1)
            ax = axes[row][0]
            for si, spairs in enumerate(series):
                color = cmap(si % 10)
                label = sub.combo_label(spairs, short=True) if spairs else None
                for xi, xv in enumerate(xs):
                    cells = sub.where(spairs + ([(x_key, xv)] if x_key else []), facet_cells)
                    if not cells:
                        continue
                    pos = xi - 0.4 + width * (si + 0.5)
                    if by_cell is not None:
                        recs = [rec for c in cells for rec in by_cell.get(c["_index"], [])]
                        vals = [v for rec in recs for v in _trial_values(rec, what)]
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
                        if label:
                            ax.plot([], [], color=color, linewidth=6, alpha=0.55, label=label)
                            label = None
                        if what in ("delay", "recovery"):
                            total = _faults_in(recs)
                            if total:
                                ax.annotate(f"{len(vals)}/{total}", xy=(pos, 1.0), xycoords=("data", "axes fraction"),
                                            xytext=(0, 2), textcoords="offset points", ha="center",
                                            va="bottom", fontsize=6.5, color=color)
                        continue
                    for c in cells:
                        if _draw_stats(ax, getter(c) or {}, pos, width, color, label):
                            label = None
                            text = note(c) if note else None
                            if text:
                                ax.annotate(text, xy=(pos, 1.0), xycoords=("data", "axes fraction"),
                                            xytext=(0, 2), textcoords="offset points", ha="center",
                                            va="bottom", fontsize=6.5, color=color)
            ax.set_xticks(range(len(xs)))
            ax.set_xticklabels([_tick(sub.label(x_key, v)) if x_key else "all" for v in xs], fontsize=8)
            ax.set_xlim(-0.5, len(xs) - 0.5)
            if x_key:
                ax.set_xlabel(io.key_label(x_key), fontsize=8.5)
            ax.set_ylabel(ylabel, fontsize=8.5)
            if logy:
                ax.set_yscale("log")
                io.nice_log_ticks(ax, "y")
            else:  # step counts: show 0 and at least one step of range
                lo_y, hi_y = ax.get_ylim()
                ax.set_ylim(min(lo_y, -0.5), max(hi_y, 1.5))
            t = (f"{part_title}: " if part_title else "") + ptitle + (
                f" — {sub.combo_label(pairs_f, short=True)}" if pairs_f else "")
            ax.set_title(_tick(t, 110), fontsize=9.5, pad=14)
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
            ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0)
        where = f"\ncells with {grid.combo_label(fixed)}" if fixed else ""
        fig.suptitle(f"{title} — {grid.summary.get('_name', '')}" + (
            "" if by_cell is None else " (from the per-trial records)") + page_note(page, len(chunks)) + where,
            fontsize=11)
        fig.tight_layout(rect=(0, 0, 1, 0.97))
        path = io.save(fig, out_dir, page_file(base, page, len(chunks)))
        text = caption
        if fixed:
            text += f" Only the cells with {grid.combo_label(fixed)} have these numbers."
        if grid.subgrid_count > 1:
            text += " Each sub-grid of the sweep's list of grids is drawn apart, over the keys it varies."
        text += (" Boxes from the per-trial records (quartiles, whiskers 5–95%, diamond the mean)."
                 if by_cell is not None else
                 " From the per-cell summary: thick bar p50–p95, thin line up to the maximum, black tick the "
                 "median, diamond the mean.")
        figures.append(io.Figure(path, title + page_note(page, len(chunks)), text))
    return figures


def _ratio_note(count, total):
    return f"{int(count)}/{int(total)}" if io.finite(count) and io.finite(total) else None


def plot_delays(grid, out_dir, name, by_cell):
    return _distribution_figure(
        grid, out_dir, f"detection_delay_{name}", "Detection delay per cell",
        "detection delay (steps)",
        [("Detection delay of faults detected while active",
          lambda c: io.dig(c, "detection", "delay_steps"), "delay",
          lambda c: _ratio_note(io.dig(c, "detection", "detected"), io.dig(c, "detection", "faults")))],
        by_cell,
        "Steps from a fault's start to the first declaration on a link it corrupts while it is active "
        "(0 = the first corrupted message is caught), over the faults detected in time only (late "
        "detections are not delays); the numbers at the top are detected/faults per cell.")


def plot_recovery(grid, out_dir, name, by_cell):
    return _distribution_figure(
        grid, out_dir, f"recovery_{name}", "Recovery and steps out of band per cell", "steps",
        [("Recovery steps: from a fault's start until E stays in band to the end of its window",
          lambda c: c.get("recovery_steps"), "recovery",
          lambda c: _ratio_note(io.dig(c, "recovery_steps", "recovered"), io.dig(c, "detection", "faults"))),
         ("Steps out of band within each fault's assessment window",
          lambda c: c.get("out_of_band_steps"), "out_of_band", None)],
        by_cell,
        "Top: steps from a fault's start to the first step from which the formation error stays within the "
        "tolerance to the end of the assessment window [start, end + recover_within) (0: it never left the "
        "band), over the faults that recovered; the numbers are recovered/faults per cell. Bottom: the "
        "number of steps of that window with the error above the tolerance, over every fault.")


def plot_formation(grid, out_dir, name, by_cell):
    return _distribution_figure(
        grid, out_dir, f"formation_error_{name}", "Formation error per cell", f"formation error ({io.unit()})",
        [("Peak formation error after convergence", lambda c: io.dig(c, "formation_error", "peak"), "peak", None),
         ("RMS formation error after the settling window", lambda c: io.dig(c, "formation_error", "rms"), "rms", None)],
        by_cell,
        "Per trial, the largest formation error from the converged step on (top; trials that never "
        "converge have none) and the RMS formation error over steps [settle_within, steps) (bottom).",
        logy=True)


# ---------------------------------------------------------------------------------------------
# Solve times


def _tail_forward(q):
    return -np.log10(np.clip(1.0 - np.asarray(q, dtype=float), 1e-6, None))


def _tail_inverse(y):
    return 1.0 - 10.0 ** (-np.asarray(y, dtype=float))


def plot_solve_cdf(grid, out_dir, name):
    plt = io.pyplot()
    cells = grid.cells
    if not any(io.finite(io.dig(c, "solve_time_us", "upper", "p50")) for c in cells):
        return []
    color_key = NP if NP in grid.swept else ("algorithm" if "algorithm" in grid.swept else grid.primary())
    color_vals = grid.values[color_key] if color_key else [None]
    numeric = bool(color_key) and grid.numeric(color_key)
    cmap = plt.get_cmap("viridis" if numeric else "tab10")
    fig, axes = plt.subplots(1, 3, figsize=(17, 5.8))
    panels = (("upper", ("solve_time_us", "upper"), "upper-layer wall time per solve"),
              ("lower", ("solve_time_us", "lower"), "lower-layer wall time per solve"),
              ("step", ("cpu_time_us", "per_step"), "thread CPU time per step (all solves)"))
    for ax, (title, path, xlabel) in zip(axes, panels):
        for vi, v in enumerate(color_vals):
            color = cmap(0.9 * vi / max(len(color_vals) - 1, 1)) if numeric else cmap(vi % 10)
            sub = grid.where([(color_key, v)]) if color_key else cells
            label = grid.label(color_key, v) if color_key else "all cells"
            first = True
            for c in sub:
                s = io.dig(c, *path) or {}
                count = io.num(s.get("count"))
                qmax = 1.0 - 0.5 / count if math.isfinite(count) and count >= 1 else 0.999
                pts = [(io.num(s.get(k)), q) for k, q in (("p50", 0.5), ("p95", 0.95), ("p99", 0.99), ("max", qmax))]
                pts = [(x, q) for x, q in pts if math.isfinite(x) and x > 0]
                if not pts:
                    continue
                ax.plot([p[0] for p in pts], [p[1] for p in pts], color=color, marker="o", markersize=3,
                        linewidth=1.0, alpha=0.8 if len(sub) > 1 else 1.0, label=label if first else None)
                first = False
        ax.set_xscale("log")
        ax.set_yscale("function", functions=(_tail_forward, _tail_inverse))
        ticks = [0.5, 0.9, 0.95, 0.99, 0.999]
        ax.set_yticks(ticks)
        ax.set_yticklabels([f"{t:g}" for t in ticks])
        ax.set_ylim(0.4, 0.9995)
        io.nice_log_ticks(ax, "x")
        ax.set_xlabel(f"{xlabel} (µs, log scale)")
        ax.set_ylabel("fraction ≤ time (tail-stretched scale)")
        ax.set_title(title.capitalize() if title != "step" else "Whole step, CPU clock")
        ax.legend(title=io.key_label(color_key) if color_key else None, fontsize=7, title_fontsize=8,
                  loc="upper left")
    fig.suptitle(f"Solve-time CDFs — {name} (approximate, from per-cell percentiles)")
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    path = io.save(fig, out_dir, f"solve_time_cdf_{name}.png")
    return [io.Figure(path, f"Solve-time CDF per layer — {name}",
                      f"Distribution of the wall time of one solve (µs, log scale) for the upper layer (DMPC, "
                      f"left) and the lower layer (MPC, middle), and of the thread's CPU time per simulation "
                      f"step (right: every solve of the step, not inflated by preemption), coloured by "
                      f"{color_key or 'cell'}. A wall-time tail that the CPU-time tail does not share is the "
                      f"machine's (the thread waited for a core); each cell's preempted fraction is in the "
                      f"report. Each line is one cell through its p50, p95, p99 and maximum (the maximum drawn "
                      f"at F = 1 − 1/(2·count)); below p50 the summary says nothing. The vertical scale "
                      f"stretches the tail (−log₁₀(1 − F)).")]


def plot_solve_vs_horizon(grid, out_dir, name):
    plt = io.pyplot()
    if NP not in grid.swept or not grid.numeric(NP):
        return []
    # Solve time depends on the problem size, hardly on faults or σ: series over the keys that
    # change the problem (algorithm, N_c, the lower horizon), the other keys pooled.
    series_keys = [k for k in grid.swept if k in ("algorithm", "horizon.nc", "lower.np", "lower.nc")]
    pooled_keys = [k for k in grid.swept if k != NP and k not in series_keys]
    series = grid.combos(series_keys) if series_keys else [[]]
    nps = grid.values[NP]
    cmap = plt.get_cmap("tab10")
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.5))
    notes, slopes, handles = [], {}, {}
    for ax, layer in zip(axes, ("upper", "lower")):
        for si, spairs in enumerate(series):
            color = cmap(si % 10)
            xs, p50, hi, p99 = [], [], [], []
            for n in nps:
                cells = grid.where(spairs + [(NP, n)])
                stats = [io.dig(c, "solve_time_us", layer) or {} for c in cells]
                w = [io.num(s.get("count")) if io.finite(s.get("count")) else 1.0 for s in stats]

                def avg(key):
                    vals = [(io.num(s.get(key)), wi) for s, wi in zip(stats, w) if io.finite(s.get(key))]
                    return sum(v * wi for v, wi in vals) / sum(wi for _, wi in vals) if vals else math.nan
                m, a95, a99 = avg("p50"), avg("p95"), avg("p99")
                if math.isfinite(m):
                    xs.append(n)
                    p50.append(m)
                    hi.append(max(a95 - m, 0) if math.isfinite(a95) else 0)
                    p99.append(a99)
            if not xs:
                continue
            label = grid.combo_label(spairs, short=True) if spairs else "all cells"
            if len(xs) >= 2 and all(x > 0 for x in xs) and all(v > 0 for v in p50):
                k = np.polyfit(np.log(xs), np.log(p50), 1)[0]
                slopes.setdefault(si, {})[layer] = k
                notes.append(f"{layer} layer{', ' + label if spairs else ''}: p50 grows as N_p^{k:.2f}")
            shift = 1.0 + 0.025 * (si - (len(series) - 1) / 2)
            xs_shifted = [x * shift for x in xs]
            handles[si] = ax.errorbar(xs_shifted, p50, yerr=[[0] * len(xs), hi], color=color, marker="o",
                                      capsize=3, linewidth=1.5)
            ax.scatter(xs_shifted, p99, marker="^", facecolor="none", edgecolor=color, s=30)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks(nps)
        ax.set_xticklabels([io.fmt(n) for n in nps])
        ax.minorticks_off()
        io.nice_log_ticks(ax, "y")
        ax.set_xlabel("prediction horizon N_p (steps, log scale)")
        ax.set_ylabel(f"{layer}-layer wall time per solve (µs, log scale)")
        ax.set_title(f"{layer.capitalize()} layer")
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
    pooled = (f"; the cells of each point differ in {', '.join(pooled_keys)} and are combined by the "
              f"count-weighted mean of their percentiles (approximate)") if pooled_keys else ""
    fig.suptitle(f"wall time per solve against the prediction horizon — {name}")
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    path = io.save(fig, out_dir, f"solve_time_vs_horizon_{name}.png")
    return [io.Figure(path, f"Solve time against N_p — {name}",
                      f"Median wall time per solve per layer (dot; bar up to p95, triangle p99) against the "
                      f"prediction horizon N_p on log–log axes, with the fitted power of N_p{pooled}. "
                      + ("; ".join(notes) + "." if notes else ""))]


# ---------------------------------------------------------------------------------------------


def sweep_name(summary, path):
    candidate = io.dig(summary, "sweep", "name")
    if isinstance(candidate, str) and candidate:
        return io.safe_name(candidate)
    base = os.path.basename(path)
    for suffix in (".json", "_summary", ".summary", "-summary"):
        if base.endswith(suffix):
            base = base[: -len(suffix)]
    return io.safe_name(base or "sweep")


def prepare(summary):
    for i, c in enumerate(summary["cells"]):
        c["_index"] = i
    return Grid(summary)


def plot_sweep(summary, out_dir, name=None, trials=None, heatmaps=None, trials_path=None):
    """Writes every figure the sweep supports; returns the list of io.Figure."""
    name = name or sweep_name(summary, summary.get("_path", "sweep"))
    summary["_name"] = name
    grid = prepare(summary)
    for pair in heatmaps or []:
        unknown = [k for k in pair if k not in grid.keys]
        if unknown:
            raise io.InputError(f"{summary['_path']}: --heatmap {','.join(pair)}: {', '.join(unknown)} "
                                f"not a grid key (grid keys: {', '.join(grid.keys)})")
    by_cell = _trial_index(grid, trials, summary["_path"], trials_path or "--trials") if trials else None
    if not summary.get("complete", True):
        io.warn(f"{summary['_path']}: the sweep is incomplete (interrupted): figures show the trials run")
    figures = []
    figures += plot_roc(grid, out_dir, name)
    figures += plot_detection(grid, out_dir, name)
    figures += plot_outcomes(grid, out_dir, name)
    if grid.swept or heatmaps:
        figures += plot_success(grid, out_dir, name, heatmaps)
    figures += plot_delays(grid, out_dir, name, by_cell)
    figures += plot_recovery(grid, out_dir, name, by_cell)
    figures += plot_formation(grid, out_dir, name, by_cell)
    figures += plot_solve_cdf(grid, out_dir, name)
    figures += plot_solve_vs_horizon(grid, out_dir, name)
    return figures


def parse_heatmaps(specs):
    if not specs:
        return None
    out = []
    for s in specs:
        parts = [p.strip() for p in s.split(",")]
        if len(parts) != 2 or not all(parts) or parts[0] == parts[1]:
            raise io.InputError(f"--heatmap {s!r}: expected two different grid keys as X,Y")
        out.append(tuple(parts))
    return out


def main():
    parser = io.make_parser(__doc__.split("\n")[0], __doc__.split("\n", 1)[1])
    parser.add_argument("summary", metavar="SUMMARY.json", help="a usvdmpc.summary/2 file")
    parser.add_argument("--out-dir", required=True, help="directory for the PNG files (created)")
    parser.add_argument("--trials", metavar="TRIALS.jsonl",
                        help="per-trial records of the same sweep (usvdmpc sweep --trials-out)")
    parser.add_argument("--name", help="name used in file names (default: the sweep's name)")
    parser.add_argument("--heatmap", action="append", metavar="X,Y",
                        help="draw the success heat map over grid keys X and Y (repeatable; default: "
                             "every pair of swept keys), one panel per combination of the other keys")
    args = parser.parse_args()
    summary = io.load_summary(args.summary)
    trials = io.load_trials(args.trials) if args.trials else None
    heatmaps = parse_heatmaps(args.heatmap)
    io.ensure_dir(args.out_dir)
    for figure in plot_sweep(summary, args.out_dir, args.name and io.safe_name(args.name), trials,
                             heatmaps, args.trials):
        print(figure.path)
    return 0


if __name__ == "__main__":
    io.run_main(main)
