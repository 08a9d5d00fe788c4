#!/usr/bin/python3
"""Writes a synthetic usvdmpc.summary/1 (SPEC §13) and its trials.jsonl for the analysis tests.

The numbers come from a made-up model (seeded), not from the simulator: they only need the
shape of a real summary — a grid over σ, N_p, algorithm and fault present/absent, nulls where
post-verification is off, per-cell statistics computed from the per-trial records.

    make_fixture.py OUT_DIR      → OUT_DIR/summary_fixture.json, OUT_DIR/trials_fixture.jsonl
"""

import itertools
import json
import math
import os
import random
import sys

sys.dont_write_bytecode = True  # no __pycache__ beside the scripts
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import usvdmpc_io as io  # noqa: E402

FAULT = {"type": "bias", "link": [2, 4], "start": 17, "end": 30, "magnitude": 1.0,
         "direction": 1.5707963267948966}
GRID = {
    "pv.sigma": [0.1, 0.25, 0.5, 1.0],
    "faults": [[FAULT], []],
    "algorithm": ["dmpc_pv", "dmpc_no_pv"],
    "horizon.np": [3, 5, 10],
}
TRIALS = 12


def percentile(values, q):
    values = sorted(values)
    if not values:
        return None
    pos = (len(values) - 1) * q
    lo, hi = math.floor(pos), math.ceil(pos)
    return values[lo] + (values[hi] - values[lo]) * (pos - lo)


def stats(values, count=False):
    values = [v for v in values if v is not None]
    if not values:
        out = {"mean": None, "p50": None, "p95": None, "max": None}
    else:
        out = {"mean": sum(values) / len(values), "p50": percentile(values, 0.5),
               "p95": percentile(values, 0.95), "max": max(values)}
    if count:
        out = {"count": len(values), **out}
        out["p99"] = percentile(values, 0.99) if values else None
    return out


def trial(rng, params, cell, k, seed):
    sigma, has_fault = params["pv.sigma"], bool(params["faults"])
    pv = params["algorithm"] == "dmpc_pv"
    np_ = params["horizon.np"]
    magnitude = rng.uniform(0.3, 1.5)
    start = rng.randint(12, 25)
    gust = rng.uniform(0.0, 0.3)
    false_alarms = sum(rng.random() < math.exp(-sigma / (0.05 + gust * 0.4)) for _ in range(6)) if pv else 0
    faults = []
    if has_fault:
        detected = (magnitude >= sigma * rng.uniform(0.8, 1.2)) if pv else None
        delay = (0 if rng.random() < 0.8 else rng.randint(1, 3)) if detected else None
        if pv and detected:
            recovery = rng.choice([0, 0, 1, 2, 3])
        else:
            recovery = None if rng.random() < 0.7 else rng.randint(8, 20)
        faults.append({"detected": detected, "detection_delay": delay, "recovery_steps": recovery,
                       "peak_formation_error": (0.02 if detected else magnitude) * rng.uniform(0.8, 1.2)})
    success = all(f["recovery_steps"] is not None and f["recovery_steps"] <= 10 for f in faults) \
        and false_alarms == 0
    upper = [round(rng.lognormvariate(math.log(6.0 * np_ ** 1.6), 0.5), 1) for _ in range(10)]
    lower = [round(rng.lognormvariate(math.log(4.0 * np_ ** 1.3), 0.6), 1) for _ in range(10)]
    return {
        "cell": cell, "trial": k, "seed": seed,
        "draws": {"faults[0].magnitude": magnitude, "faults[0].start": start,
                  "disturbance.gust.std": gust},
        "metrics": {"converged_step": 6, "final_formation_error": rng.uniform(0, 0.05),
                    "peak_formation_error": rng.uniform(0.01, 0.1),
                    "rms_formation_error": rng.uniform(0.001, 0.02), "false_alarms": false_alarms,
                    "success": success, "diverged": False, "faults": faults},
        "solve_time_us": {"upper": upper, "lower": lower},
    }


def summarize(params, records):
    n = len(records)
    ok = sum(r["metrics"]["success"] for r in records)
    pv = params["algorithm"] == "dmpc_pv"
    faults = [f for r in records for f in r["metrics"]["faults"]]
    detected = sum(1 for f in faults if f["detected"]) if pv else None
    fa = sum(1 for r in records if r["metrics"]["false_alarms"] > 0)

    def rate(k, m):
        return (k / m, list(io.wilson(k, m))) if m and k is not None else (None, None)

    srate, sci = rate(ok, n)
    drate, dci = rate(detected, len(faults)) if pv else (None, None)
    frate, fci = rate(fa, n) if pv else (None, None)
    rec = [f["recovery_steps"] for f in faults if f["recovery_steps"] is not None]
    upper = [x for r in records for x in r["solve_time_us"]["upper"]]
    lower = [x for r in records for x in r["solve_time_us"]["lower"]]
    m = [r["metrics"] for r in records]
    return {
        "params": params, "trials": n,
        "success": {"count": ok, "rate": srate, "ci95": sci},
        "detection": {"faults": len(faults), "detected": detected, "rate": drate, "ci95": dci,
                      "delay_steps": stats([f["detection_delay"] for f in faults]),
                      "false_alarm_trials": fa if pv else None, "false_alarm_rate": frate,
                      "false_alarm_ci95": fci},
        "recovery_steps": {"recovered": len(rec), **stats(rec)},
        "formation_error": {k: stats([x[f"{k}_formation_error"] for x in m]) for k in ("peak", "final", "rms")},
        "solve_time_us": {"upper": stats(upper, count=True), "lower": stats(lower, count=True)},
        "solver": {"upper": {"failures": 0, "mean_iterations": 2.1}, "lower": {"failures": 0, "mean_iterations": 6.0}},
        "diverged": 0,
    }


def main():
    out_dir = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
    rng = random.Random(2023)
    keys = list(GRID)
    cells, lines = [], []
    for index, combo in enumerate(itertools.product(*(GRID[k] for k in keys))):
        params = dict(zip(keys, combo))
        records = [trial(rng, params, index, k, 1000 + k) for k in range(TRIALS)]
        lines += records
        cells.append(summarize(params, records))
    summary = {
        "schema": io.SUMMARY_SCHEMA,
        "meta": {"version": "0.0.0-fixture", "git_commit": "fixture", "compiler": "none",
                 "build_type": "Release", "ceres_version": "2.1.0", "eigen_version": "3.4.0",
                 "threads": 2, "trials": TRIALS * len(cells), "wall_seconds": 1.0,
                 "trials_per_second": TRIALS * len(cells), "seed": 7},
        "sweep": {"scenario": "paper_faults.json", "seed": 7, "trials": TRIALS, "grid": GRID,
                  "random": {"faults[0].magnitude": {"uniform": [0.3, 1.5]},
                             "faults[0].start": {"uniform_int": [12, 25]},
                             "disturbance.gust.std": {"uniform": [0.0, 0.3]}}},
        "cells": cells,
    }
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "summary_fixture.json"), "w") as f:
        json.dump(summary, f, indent=1)
    with open(os.path.join(out_dir, "trials_fixture.jsonl"), "w") as f:
        for r in lines:
            f.write(json.dumps(r, separators=(",", ":")) + "\n")


if __name__ == "__main__":
    main()
