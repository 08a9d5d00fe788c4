#!/usr/bin/env python3
"""Prints the table of a usvdmpc_bench JSON file (scripts/bench.sh).

One row per benchmark, from the median aggregate when the run has
repetitions (else the single run): time per benchmark iteration, then the
counters. Below the table: Ceres/reference p50 ratios, the issue-4 targets at
N_p = 5, and the growth exponent of p50 in N_p (least-squares slope of
log p50 against log N_p).

    bench_table.py results/bench.json
"""
import json
import math
import re
import sys


def rows(doc):
    """name -> run (median aggregate preferred)."""
    out = {}
    for b in doc["benchmarks"]:
        name = b.get("run_name", b["name"])
        if b.get("run_type") == "aggregate":
            if b.get("aggregate_name") == "median":
                out[name] = b
        elif name not in out or out[name].get("run_type") != "aggregate":
            out.setdefault(name, b)
    return out


def fmt(x):
    if x is None:
        return "-"
    if x >= 100:
        return f"{x:.0f}"
    if x >= 10:
        return f"{x:.1f}"
    return f"{x:.2f}"


def slope(points):
    """Least-squares slope of log y against log x."""
    pts = [(math.log(x), math.log(y)) for x, y in points if y and y > 0]
    if len(pts) < 2:
        return None
    mx = sum(p[0] for p in pts) / len(pts)
    my = sum(p[1] for p in pts) / len(pts)
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    return sum((p[0] - mx) * (p[1] - my) for p in pts) / sxx


def main(path):
    with open(path) as f:
        doc = json.load(f)
    runs = rows(doc)
    ctx = doc.get("context", {})
    print(f"# {ctx.get('host_name', '?')}, {ctx.get('num_cpus', '?')} CPUs, "
          f"{ctx.get('date', '')}; medians of repetitions")
    cols = ["p50_us", "p95_us", "p99_us", "iterations_mean", "us_per_iteration",
            "allocs_per_solve", "trials_per_second"]
    head = f"{'benchmark':<26} {'time':>10}  " + " ".join(f"{c:>17}" for c in cols)
    print(head)
    print("-" * len(head))
    for name, b in runs.items():
        t = f"{fmt(b['real_time'])} {b.get('time_unit', 'ns')}"
        vals = " ".join(f"{fmt(b.get(c)):>17}" for c in cols)
        print(f"{name:<26} {t:>10}  {vals}")

    def p50(name):
        b = runs.get(name)
        return b.get("p50_us") if b else None

    print("\nCeres p50 / reference p50 (target at N_p = 5: <= 8)")
    for name in runs:
        m = re.match(r"BM_(Upper|Lower)Solve/(.*)", name)
        if not m:
            continue
        ref = p50(f"BM_{m.group(1)}Reference/{m.group(2)}")
        if ref:
            print(f"  {name:<24} {p50(name) / ref:6.2f}")

    print("\nissue-4 targets (N_p = 5, one thread)")
    trial = runs.get("BM_Trial")
    checks = [
        ("upper p50, 2 neighbours <= 40 us", p50("BM_UpperSolve/5/2"), 40.0),
        ("lower p50 <= 25 us", p50("BM_LowerSolve/5"), 25.0),
        ("BM_Trial <= 30 ms",
         trial["real_time"] * {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}[trial["time_unit"]]
         if trial else None, 30.0),
    ]
    for label, value, limit in checks:
        state = "-" if value is None else ("ok" if value <= limit else "MISSED")
        print(f"  {label:<36} {fmt(value):>8}  {state}")

    def run(name, key):
        b = runs.get(name)
        return b.get(key, b.get(key.replace("run_", ""))) if b else None

    print("\nissue-12 goals (run times, the thread's CPU time where it was preempted)")
    ratio_goals = {("Upper", 3): 5.0, ("Upper", 5): 3.0, ("Upper", 10): 2.0, ("Upper", 20): 2.0,
                   ("Lower", 5): 2.0, ("Lower", 10): 2.0, ("Lower", 20): 2.0}
    for (layer, np_), limit in ratio_goals.items():
        suffix = "/2" if layer == "Upper" else ""
        c = run(f"BM_{layer}Solve/{np_}{suffix}", "run_p50_us")
        r = run(f"BM_{layer}Reference/{np_}{suffix}", "run_p50_us")
        value = c / r if c and r else None
        state = "-" if value is None else ("ok" if value <= limit else "MISSED")
        print(f"  {layer.lower()} N_p {np_:<2} Ceres/floor p50 <= {limit:<3}   {fmt(value):>8}  {state}")
    for family in ("UpperSolve", "UpperReference", "LowerSolve", "LowerReference"):
        suffix = "/2" if family.startswith("Upper") else ""
        for np_ in (3, 5, 10, 20):
            name = f"BM_{family}/{np_}{suffix}"
            p50_, p99_ = run(name, "run_p50_us"), run(name, "run_p99_us")
            if not p50_ or p99_ is None:
                continue
            value = p99_ / p50_
            state = "ok" if value <= 10.0 else "MISSED"
            b = runs[name]
            settled = ""
            if b.get("settled_run_p50_us"):
                settled = (f"  after start-up "
                           f"{fmt(b['settled_run_p99_us'] / b['settled_run_p50_us'])}")
            print(f"  {name:<24} p99/p50 <= 10 {fmt(value):>8}  {state}{settled}")
    for np_ in (5, 20):
        c, r = runs.get(f"BM_TrialHorizon/{np_}/0/0"), runs.get(f"BM_TrialHorizon/{np_}/0/1")
        if c and r:
            value = r["cpu_time"] / c["cpu_time"]
            state = "ok" if np_ != 5 or value <= 0.45 else "MISSED"
            print(f"  trial N_p {np_:<2} N_c 4, reference/Ceres CPU {'<= 0.45' if np_ == 5 else '':<7}"
                  f" {fmt(value):>8}  {state if np_ == 5 else ''}")

    print("\np50 growth exponent in N_p (fit over N_p = 3, 5, 10, 20)")
    for family, suffix in [("UpperSolve", "/2"), ("UpperReference", "/2"),
                           ("LowerSolve", ""), ("LowerReference", "")]:
        pts = []
        for np_ in (3, 5, 10, 20):
            v = p50(f"BM_{family}/{np_}{suffix}")
            if v:
                pts.append((np_, v))
        s = slope(pts)
        if s is not None:
            print(f"  BM_{family}/N_p{suffix:<4} exponent {s:4.2f}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/bench.json")
