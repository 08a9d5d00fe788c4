#!/usr/bin/python3
"""Paired comparison of two cells of a sweep, from its per-trial records (trials.jsonl).

Trial k sees the same draws, gusts and link noise in every cell of a sweep (common random
numbers), so the cells' trials pair by index: the difference at trial k is the cells', not
luck. For cells A and B, over the trials completed in both:

  success, detection, false alarm
                       McNemar's exact test: the two-sided binomial test (p = 1/2) on the
                       discordant pairs (A yes / B no against A no / B yes); detection pairs
                       fault j of trial k in A with the same fault in B, false alarm (a trial
                       with one) trial k with trial k, both where post-verification runs in
                       both cells
  peak_formation_error, rms_formation_error (per trial, where both have one),
  detection_delay (per fault, where both detected it in time),
  recovery_steps (per fault, where both recovered)
                       the mean paired difference B − A with a paired bootstrap 95% interval
                       (percentile, --resamples resamples of the pairs, seeded by --seed)

A cell is given by its index or by a params match, KEY=VALUE[,KEY=VALUE...] (VALUE as JSON,
else as a string), e.g.

    compare_cells.py trials.jsonl --cells algorithm=dmpc_pv algorithm=dmpc_no_pv
    compare_cells.py trials.jsonl --cells 3 5 --out-dir results/paired

A match may select several cells on each side: they are paired on the values of every other
key (one comparison per pair, e.g. per σ). Prints a table; with --out-dir also writes
paired_A_vs_B.json and paired_A_vs_B.png (discordant pairs, and B against A per metric).
"""

import json
import math
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ beside the scripts
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import usvdmpc_io as io  # noqa: E402

RESAMPLES = 10000
SEED = 20230113
BINARY = ("success", "detection", "false_alarm")
CONTINUOUS = (
    ("peak_formation_error", f"peak formation error ({io.unit()})", "trial"),
    ("rms_formation_error", f"RMS formation error ({io.unit()})", "trial"),
    ("detection_delay", "detection delay (steps)", "fault"),
    ("recovery_steps", "recovery steps", "fault"),
)


# ---------------------------------------------------------------------------------------------
# Statistics


def mcnemar_exact(a_only, b_only):
    """Two-sided exact McNemar p-value: the binomial test of a_only successes in a_only + b_only
    discordant pairs at p = 1/2 (1 when there is no discordant pair)."""
    n = a_only + b_only
    if n == 0:
        return 1.0
    k = min(a_only, b_only)
    # sum_{i<=k} C(n, i) / 2^n, exactly in integers, then doubled (the distribution is symmetric).
    tail = sum(math.comb(n, i) for i in range(k + 1))
    return min(1.0, 2.0 * tail / 2 ** n)


def binary_pairs(a_values, b_values):
    """Counts of (A, B) outcome pairs over the keys both have a non-null value for."""
    keys = [k for k in a_values if k in b_values and a_values[k] is not None and b_values[k] is not None]
    both = sum(1 for k in keys if a_values[k] and b_values[k])
    a_only = sum(1 for k in keys if a_values[k] and not b_values[k])
    b_only = sum(1 for k in keys if not a_values[k] and b_values[k])
    neither = len(keys) - both - a_only - b_only
    n = len(keys)
    return {"pairs": n, "both": both, "a_only": a_only, "b_only": b_only, "neither": neither,
            "a_rate": (both + a_only) / n if n else None, "b_rate": (both + b_only) / n if n else None,
            "discordant": a_only + b_only, "p_value": mcnemar_exact(a_only, b_only) if n else None}


def paired_difference(a_values, b_values, resamples=RESAMPLES, seed=SEED):
    keys = [k for k in a_values if k in b_values and io.finite(a_values[k]) and io.finite(b_values[k])]
    if not keys:
        return {"pairs": 0, "mean_a": None, "mean_b": None, "mean_difference": None, "ci95": None,
                "median_difference": None, "_a": [], "_b": []}
    a = [float(a_values[k]) for k in keys]
    b = [float(b_values[k]) for k in keys]
    d = sorted(y - x for x, y in zip(a, b))
    mid = len(d) // 2
    median = d[mid] if len(d) % 2 else 0.5 * (d[mid - 1] + d[mid])
    ci = io.bootstrap_mean_ci([y - x for x, y in zip(a, b)], resamples, seed)
    return {"pairs": len(keys), "mean_a": sum(a) / len(a), "mean_b": sum(b) / len(b),
            "mean_difference": sum(d) / len(d), "ci95": list(ci) if ci else None,
            "median_difference": median, "_a": a, "_b": b}


# ---------------------------------------------------------------------------------------------
# Cells and their trials


class Trials:
    """The completed trial records of one sweep, by cell."""

    def __init__(self, records, path):
        self.path = path
        hashes = {r.get("sweep_hash") for r in records}
        if len(hashes) > 1:
            raise io.InputError(f"{path}: lines of {len(hashes)} different sweeps (sweep_hash "
                                f"{', '.join(sorted(map(str, hashes)))}); compare cells of one sweep")
        self.params = {}
        self.by_cell = {}
        for r in records:
            cell = r["cell"]
            if cell in self.params and io.hashable(self.params[cell]) != io.hashable(r["params"]):
                raise io.InputError(f"{path}:{r['_line']}: params: cell {cell} has other params on an "
                                    f"earlier line")
            self.params[cell] = r["params"]
            if io.completed(r) is not None:
                self.by_cell.setdefault(cell, {})[r["trial"]] = io.completed(r)
        self.keys = []
        for p in self.params.values():
            for k in p:
                if k not in self.keys:
                    self.keys.append(k)

    def select(self, spec):
        """The cells a --cells argument names: an index, or KEY=VALUE[,KEY=VALUE...]."""
        text = spec.strip()
        if text.isdigit():
            cell = int(text)
            if cell not in self.params:
                raise io.InputError(f"{self.path}: --cells {spec}: no cell {cell} in the file (cells "
                                    f"{min(self.params)}–{max(self.params)})")
            return [cell], []
        pairs = []
        for part in _split(text):
            if "=" not in part:
                raise io.InputError(f"--cells {spec!r}: expected a cell index or KEY=VALUE[,KEY=VALUE...]")
            key, value = part.split("=", 1)
            key = key.strip()
            if key not in self.keys:
                raise io.InputError(f"{self.path}: --cells {spec}: {key!r} is not a grid key (keys: "
                                    f"{', '.join(self.keys)})")
            try:
                parsed = json.loads(value)
            except json.JSONDecodeError:
                parsed = value.strip()
            pairs.append((key, parsed))
        cells = [c for c, p in sorted(self.params.items())
                 if all(_same(p.get(k), v) for k, v in pairs)]
        if not cells:
            raise io.InputError(f"{self.path}: --cells {spec}: no cell has these params")
        return cells, [k for k, _ in pairs]

    def label(self, cell, keys=None):
        p = self.params[cell]
        keys = [k for k in (keys or self.varying()) if k in p]
        return f"cell {cell}" + (" (" + ", ".join(f"{k}={io.value_label(k, p[k])}" for k in keys) + ")" if keys else "")

    def varying(self):
        return [k for k in self.keys if len({io.hashable(p.get(k)) for p in self.params.values()}) > 1]


def _split(text):
    """Splits KEY=VALUE,KEY=VALUE at the commas outside brackets and quotes."""
    out, depth, quote, start = [], 0, False, 0
    for i, ch in enumerate(text):
        if ch == '"':
            quote = not quote
        elif not quote and ch in "[{":
            depth += 1
        elif not quote and ch in "]}":
            depth -= 1
        elif not quote and depth == 0 and ch == ",":
            out.append(text[start:i])
            start = i + 1
    out.append(text[start:])
    return [p for p in out if p.strip()]


def _same(a, b):
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool) \
            and not isinstance(b, bool):
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)
    return io.hashable(a) == io.hashable(b)


def pair_cells(trials, a_spec, b_spec):
    """[(a, b)] cell pairs for two --cells arguments: one each, or as many as the matches give,
    paired on the keys neither argument names."""
    a_cells, a_keys = trials.select(a_spec)
    b_cells, b_keys = trials.select(b_spec)
    if len(a_cells) == 1 and len(b_cells) == 1:
        return [(a_cells[0], b_cells[0])]
    named = set(a_keys) | set(b_keys)
    rest = [k for k in trials.keys if k not in named]

    def rest_of(cell):
        return io.hashable({k: trials.params[cell].get(k) for k in rest})
    b_by = {}
    for b in b_cells:
        b_by.setdefault(rest_of(b), []).append(b)
    pairs = []
    for a in a_cells:
        match = [b for b in b_by.get(rest_of(a), []) if b != a]
        if len(match) != 1:
            raise io.InputError(f"{trials.path}: --cells {a_spec} {b_spec}: cell {a} has {len(match)} "
                                f"counterparts with the same {', '.join(rest) or 'params'}; name the cells "
                                f"more precisely (or by index)")
        pairs.append((a, match[0]))
    if not pairs:
        raise io.InputError(f"{trials.path}: --cells {a_spec} {b_spec}: no pair of cells")
    return pairs


def _per_trial(trials, cell, what):
    return {k: m.get(what) for k, m in trials.by_cell.get(cell, {}).items()}


def _per_fault(trials, cell, what, only=None):
    out = {}
    for k, m in trials.by_cell.get(cell, {}).items():
        for j, f in enumerate(m.get("faults") or []):
            if only is None or f.get(only):
                out[(k, j)] = f.get(what)
    return out


def compare(trials, a, b, resamples=RESAMPLES, seed=SEED):
    """The paired comparison of cells a and b (dict; `_a`/`_b` hold the paired values)."""
    common = sorted(set(trials.by_cell.get(a, {})) & set(trials.by_cell.get(b, {})))
    out = {"a": {"cell": a, "params": trials.params[a], "trials": len(trials.by_cell.get(a, {}))},
           "b": {"cell": b, "params": trials.params[b], "trials": len(trials.by_cell.get(b, {}))},
           "paired_trials": len(common), "difference": "B - A", "resamples": resamples, "seed": seed}
    out["success"] = binary_pairs(_per_trial(trials, a, "success"), _per_trial(trials, b, "success"))
    det = binary_pairs(_per_fault(trials, a, "detected"), _per_fault(trials, b, "detected"))
    out["detection"] = det if det["pairs"] else None
    # A trial with a false alarm, where both cells run post-verification.
    fa = binary_pairs(*({k: ((m.get("false_alarms") or 0) > 0 if m.get("post_verification") else None)
                         for k, m in trials.by_cell.get(c, {}).items()} for c in (a, b)))
    out["false_alarm"] = fa if fa["pairs"] else None
    out["differences"] = {}
    for key, _, level in CONTINUOUS:
        if level == "trial":
            av, bv = _per_trial(trials, a, key), _per_trial(trials, b, key)
        elif key == "detection_delay":
            av, bv = _per_fault(trials, a, key, only="detected"), _per_fault(trials, b, key, only="detected")
        else:
            av, bv = _per_fault(trials, a, key), _per_fault(trials, b, key)
        out["differences"][key] = paired_difference(av, bv, resamples, seed)
    return out


def public(result):
    """The result without the paired values (for JSON)."""
    out = dict(result)
    out["differences"] = {k: {kk: vv for kk, vv in v.items() if not kk.startswith("_")}
                          for k, v in result["differences"].items()}
    return out


# ---------------------------------------------------------------------------------------------
# Output


def fmt_p(p):
    if p is None:
        return "—"
    return f"{p:.3g}" if p >= 1e-4 else f"{p:.2e}"


def binary_text(b):
    if not b:
        return "—"
    return (f"A {io.fmt_rate(b['a_rate'])} vs B {io.fmt_rate(b['b_rate'])}; discordant {b['a_only']} (A only) / "
            f"{b['b_only']} (B only) of {b['pairs']}; McNemar exact p = {fmt_p(b['p_value'])}")


def diff_text(d):
    if not d or not d["pairs"]:
        return "—"
    return (f"B − A = {io.fmt(d['mean_difference'])}{io.fmt_ci(d['ci95'])} (mean of {d['pairs']} pairs; "
            f"A {io.fmt(d['mean_a'])}, B {io.fmt(d['mean_b'])}; median difference {io.fmt(d['median_difference'])})")


def table(trials, results):
    lines = []
    for r in results:
        lines.append(f"A = {trials.label(r['a']['cell'])}")
        lines.append(f"B = {trials.label(r['b']['cell'])}")
        lines.append(f"  {'paired trials':<22}{r['paired_trials']}")
        lines.append(f"  {'success':<22}{binary_text(r['success'])}")
        lines.append(f"  {'detection (faults)':<22}{binary_text(r['detection'])}")
        lines.append(f"  {'false alarm (trials)':<22}{binary_text(r['false_alarm'])}")
        for key, label, _ in CONTINUOUS:
            lines.append(f"  {key:<22}{diff_text(r['differences'][key])}")
        lines.append("")
    return "\n".join(lines)


def plot(trials, result, out_dir, name):
    plt = io.pyplot()
    import numpy as np
    diffs = [(key, label) for key, label, _ in CONTINUOUS if result["differences"][key]["pairs"]]
    n = 1 + len(diffs)
    fig, axes = plt.subplots(1, n, figsize=(3.6 * n + 0.8, 4.0), squeeze=False)
    ax = axes[0][0]
    rows = [(what, result[what]) for what in BINARY if result[what]]
    for i, (what, b) in enumerate(rows):
        ax.bar(i - 0.2, b["a_only"], width=0.38, color="#1f77b4", label="A yes, B no" if i == 0 else None)
        ax.bar(i + 0.2, b["b_only"], width=0.38, color="#ff7f0e", label="A no, B yes" if i == 0 else None)
        ax.text(i, max(b["a_only"], b["b_only"]) + 0.3, f"p = {fmt_p(b['p_value'])}", ha="center", fontsize=8)
    ax.set_ylim(0, max([max(b["a_only"], b["b_only"]) for _, b in rows] + [1]) * 1.25 + 0.5)
    ax.set_xticks(range(len(rows)))
    ax.set_xticklabels([w for w, _ in rows])
    ax.set_ylabel("discordant pairs")
    ax.set_title("McNemar (exact)", fontsize=9)
    ax.legend(fontsize=7)
    for ax, (key, label) in zip(axes[0][1:], diffs):
        d = result["differences"][key]
        a, b = np.array(d["_a"]), np.array(d["_b"])
        ax.scatter(a, b, s=12, alpha=0.6, color="#2ca02c")
        lo, hi = float(min(a.min(), b.min())), float(max(a.max(), b.max()))
        pad = 0.05 * (hi - lo) if hi > lo else 0.5
        ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], color="0.5", linestyle=":")
        ax.set_xlabel(f"A: {label}", fontsize=8)
        ax.set_ylabel(f"B: {label}", fontsize=8)
        ax.set_title(f"B − A = {io.fmt(d['mean_difference'])}{io.fmt_ci(d['ci95'])}", fontsize=8.5)
    fig.suptitle(f"Paired trials: A = {trials.label(result['a']['cell'])}\nB = {trials.label(result['b']['cell'])}",
                 fontsize=9.5)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.14, top=0.8, wspace=0.35)
    return io.save(fig, out_dir, f"{name}.png")


def auto_pairs(trials, limit=12):
    """The comparisons a report makes by itself: Algorithm 1 (dmpc_pv) against each other
    algorithm at equal other params, else neighbouring thresholds (σ, a detector's threshold)
    at equal other params. Returns ([(a, b)], what, how many were left out)."""
    varying = trials.varying()
    pairs, what = [], ""
    algorithms = sorted({trials.params[c].get("algorithm") for c in trials.params} - {None}, key=str)
    if "algorithm" in varying and "dmpc_pv" in algorithms:
        what = "Algorithm 1 (dmpc_pv) against each other algorithm, at equal other params"
        for other in algorithms:
            if other != "dmpc_pv":
                try:
                    pairs += pair_cells(trials, "algorithm=dmpc_pv", f"algorithm={other}")
                except io.InputError:
                    continue
    else:
        key = next((k for k in ("pv.sigma", "pv.cusum.threshold", "pv.window.threshold") if k in varying), None)
        if key:
            what = f"neighbouring values of {key}, at equal other params"
            rest = [k for k in trials.keys if k != key]
            groups = {}
            for c, p in sorted(trials.params.items()):
                if io.finite(p.get(key)):
                    groups.setdefault(io.hashable({k: p.get(k) for k in rest}), []).append(c)
            # Cells with faults first: there detection and success both change with the threshold.
            def faulty(cells):
                return any((m.get("faults") or []) for m in trials.by_cell.get(cells[0], {}).values())
            for cells in sorted(groups.values(), key=lambda cells: not faulty(cells)):
                cells.sort(key=lambda c: trials.params[c][key])
                pairs += list(zip(cells, cells[1:]))
    pairs = [(a, b) for a, b in pairs if a in trials.by_cell and b in trials.by_cell]
    return pairs[:limit], what, max(len(pairs) - limit, 0)


def file_name(trials, a, b):
    return io.safe_name(f"paired_{a}_vs_{b}")


def main():
    parser = io.make_parser(__doc__.split("\n")[0], __doc__.split("\n", 1)[1])
    parser.add_argument("trials", metavar="TRIALS.jsonl", help="usvdmpc.trial/2 lines of one sweep")
    parser.add_argument("--cells", nargs=2, required=True, metavar=("A", "B"),
                        help="the two cells: indices, or KEY=VALUE[,KEY=VALUE...] params matches")
    parser.add_argument("--out-dir", help="write paired_A_vs_B.json and .png here (created)")
    parser.add_argument("--resamples", type=int, default=RESAMPLES, help=f"bootstrap resamples (default {RESAMPLES})")
    parser.add_argument("--seed", type=int, default=SEED, help=f"bootstrap seed (default {SEED})")
    args = parser.parse_args()
    if args.resamples < 100:
        parser.error("--resamples must be at least 100")
    trials = Trials(io.load_trials(args.trials), args.trials)
    pairs = pair_cells(trials, *args.cells)
    results = [compare(trials, a, b, args.resamples, args.seed) for a, b in pairs]
    print(table(trials, results), end="")
    if args.out_dir:
        io.ensure_dir(args.out_dir)
        for r in results:
            name = file_name(trials, r["a"]["cell"], r["b"]["cell"])
            path = os.path.join(args.out_dir, f"{name}.json")
            doc = {"trials_file": args.trials, **public(r)}
            try:
                with open(path, "w", encoding="utf-8") as f:
                    json.dump(doc, f, indent=1)
                    f.write("\n")
            except OSError as error:
                raise io.InputError(f"{path}: cannot write: {error.strerror}")
            print(path)
            print(plot(trials, r, args.out_dir, name))
    return 0


if __name__ == "__main__":
    io.run_main(main)
