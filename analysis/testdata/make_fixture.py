#!/usr/bin/python3
"""Writes a synthetic usvdmpc.summary/2 (SPEC §13) and its usvdmpc.trial/2 lines for the analysis
tests, for a CLI without `sweep`.

The numbers come from a made-up model (seeded), not from the simulator: they only need the
shape of a real summary — a grid over σ, N_p, algorithm and fault present/absent, nulls where
post-verification is off, per-cell statistics from the per-trial records, and `roc` built the
way the C++ side builds it (per detector and combination of the other params, false alarms
from the fault-free twin cell).

    make_fixture.py OUT_DIR      → OUT_DIR/summary_fixture.json, OUT_DIR/trials_fixture.jsonl
"""

import argparse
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
    "algorithm": ["dmpc_pv", "dmpc_no_pv"],
    "faults": [[], [FAULT]],
    "horizon.np": [3, 5, 10],
    "pv.sigma": [0.1, 0.25, 0.5, 1.0],
}
TRIALS = 12
HASH = "00f1c7e5a0000001"


def percentile(values, q):
    values = sorted(values)
    if not values:
        return None
    pos = (len(values) - 1) * q
    lo, hi = math.floor(pos), math.ceil(pos)
    return values[lo] + (values[hi] - values[lo]) * (pos - lo)


def stats(values, count=False, p99=False):
    values = [v for v in values if v is not None]
    out = {"mean": sum(values) / len(values) if values else None, "p50": percentile(values, 0.5),
           "p95": percentile(values, 0.95), "max": max(values) if values else None}
    if p99:
        out["p99"] = percentile(values, 0.99)
    if count:
        out = {"count": len(values), **out}
    return out


def rate(k, n):
    return {"count": k, "rate": k / n if n else None, "ci95": list(io.wilson(k, n)) if n else None}


def trial(rng, params, cell, k, seed):
    sigma, has_fault = params["pv.sigma"], bool(params["faults"])
    pv = params["algorithm"] == "dmpc_pv"
    np_ = params["horizon.np"]
    magnitude = rng.uniform(0.3, 1.5)
    gust = rng.uniform(0.0, 0.3)
    false_alarms = sum(rng.random() < math.exp(-sigma / (0.05 + gust * 0.4)) for _ in range(6)) if pv else 0
    faults = []
    if has_fault:
        detected = (magnitude >= sigma * rng.uniform(0.8, 1.2)) if pv else None
        late = (not detected and rng.random() < 0.4) if pv else None
        delay = (0 if rng.random() < 0.8 else rng.randint(1, 3)) if detected else None
        recovery = rng.choice([0, 0, 1, 2, 3]) if detected else (None if rng.random() < 0.7 else rng.randint(8, 20))
        onset = None if recovery == 0 else 18
        faults.append({"detected": detected, "detection_delay": delay, "detected_late": late,
                       "late_after_end": rng.randint(0, 2) if late else None, "onset": onset,
                       "recovery_steps": recovery, "out_of_band_steps": 0 if onset is None else rng.randint(1, 20),
                       "peak_formation_error": (0.02 if detected else magnitude) * rng.uniform(0.8, 1.2)})
    excursions = [] if all(f["onset"] is None for f in faults) else [
        {"start": 18, "length": rng.choice([None, 12]), "peak_formation_error": magnitude}]
    success = all(f["recovery_steps"] is not None and f["recovery_steps"] <= 10 for f in faults) \
        and false_alarms == 0
    metrics = {"converged_step": 6, "final_formation_error": rng.uniform(0, 0.05),
               "peak_formation_error": rng.uniform(0.01, 0.1), "rms_formation_error": rng.uniform(0.001, 0.02),
               "excursions": excursions, "longest_excursion": max([x["length"] or 32 for x in excursions], default=0),
               "unrecovered": any(x["length"] is None for x in excursions),
               "false_alarms": false_alarms if pv else None,
               "isolated_vessels": 1 if false_alarms > 3 else 0, "diverged": False, "success": success,
               "post_verification": pv, "faults": faults}
    times = {"upper": [rng.lognormvariate(math.log(6.0 * np_ ** 1.6), 0.5) for _ in range(10)],
             "lower": [rng.lognormvariate(math.log(4.0 * np_ ** 1.3), 0.6) for _ in range(10)]}
    line = {"schema": io.TRIAL_SCHEMA, "sweep": None, "sweep_hash": HASH, "cell": cell, "params": params,
            "trial": k, "seed": seed, "draws": {"faults[0].magnitude": magnitude, "disturbance.gust.std": gust},
            "status": "completed", "metrics": metrics,
            "solver": {layer: {"solves": 10, "iterations": 20, "failures": 0, "not_converged": 0}
                       for layer in ("upper", "lower")},
            "scenario": {"name": "fixture"}}
    return line, times


def summarize(params, records, times):
    n = len(records)
    pv = params["algorithm"] == "dmpc_pv"
    m = [r["metrics"] for r in records]
    faults = [f for x in m for f in x["faults"]]
    detected = sum(1 for f in faults if f["detected"])
    late = sum(1 for f in faults if f["detected_late"])
    fa = sum(1 for x in m if (x["false_alarms"] or 0) > 0)
    null_rate = {"count": None, "rate": None, "ci95": None}
    det_rate = rate(detected, len(faults)) if pv else null_rate
    fa_rate = rate(fa, n) if pv else null_rate
    rec = [f["recovery_steps"] for f in faults if f["recovery_steps"] is not None]
    wall = {layer: stats([x for t in times for x in t[layer]], count=True, p99=True) for layer in ("upper", "lower")}
    steps = [sum(t["upper"]) / 2 + sum(t["lower"]) / 2 for t in times]
    cpu = {"per_step": stats(steps, count=True, p99=True), "preempted_fraction": 0.1,
           "preempted_us_per_step": stats([0.0], count=True, p99=True)}
    return {
        "params": params, "grid_index": 0, "grid_keys": list(params), "detector": "threshold" if pv else None,
        "faults_per_trial": len(params["faults"]),
        "trials": n, "invalid_trials": 0, "failed_trials": 0,
        "success": rate(sum(x["success"] for x in m), n),
        "detection": {"faults": len(faults), "detected": detected if pv else None,
                      "rate": det_rate["rate"] if faults else None, "ci95": det_rate["ci95"] if faults else None,
                      "late": rate(late, len(faults)) if pv and faults else null_rate,
                      "delay_steps": stats([f["detection_delay"] for f in faults]),
                      "late_after_end_steps": stats([f["late_after_end"] for f in faults]),
                      "false_alarm_trials": fa if pv else None, "false_alarm_rate": fa_rate["rate"],
                      "false_alarm_ci95": fa_rate["ci95"], "false_alarms": sum(x["false_alarms"] or 0 for x in m) if pv else None},
        "recovery_steps": {"recovered": len(rec), "out_of_band": sum(f["onset"] is not None for f in faults), **stats(rec)},
        "out_of_band_steps": stats([f["out_of_band_steps"] for f in faults]),
        "excursions": {"trials": sum(bool(x["excursions"]) for x in m),
                       "unrecovered_trials": sum(x["unrecovered"] for x in m),
                       "longest": stats([x["longest_excursion"] for x in m])},
        "isolated": {**rate(sum(x["isolated_vessels"] > 0 for x in m), n),
                     "vessels_mean": sum(x["isolated_vessels"] for x in m) / n},
        "converged_step": stats([x["converged_step"] for x in m]),
        "formation_error": {k: stats([x[f"{k}_formation_error"] for x in m]) for k in ("peak", "final", "rms")}
        | {"fault_peak": stats([f["peak_formation_error"] for f in faults])},
        "solve_time_us": wall,
        "cpu_time_us": cpu,
        "solver": {layer: {"solves": 10 * n, "failures": 0, "not_converged": 0, "mean_iterations": 2.0}
                   for layer in ("upper", "lower")},
        "diverged": 0, "stopped_by_rule": False, "state": {},
    }


def roc(cells):
    """The C++ rule: one curve per detector and the other params, over pv.sigma; false alarms from
    the fault-free twin (params equal but for `faults`)."""
    curves = {}
    for i, c in enumerate(cells):
        if c["detector"] is None or c["faults_per_trial"] == 0:
            continue
        others = {k: v for k, v in c["params"].items() if k != "pv.sigma"}
        curves.setdefault(json.dumps(others, sort_keys=True), (others, []))[1].append(i)
    out = []
    for others, members in curves.values():
        points = []
        for i in members:
            c = cells[i]
            mine = {k: v for k, v in c["params"].items() if k != "faults"}
            twin = next((j for j, d in enumerate(cells) if d["faults_per_trial"] == 0 and
                         {k: v for k, v in d["params"].items() if k != "faults"} == mine), None)
            f = cells[twin] if twin is not None else c
            d = c["detection"]
            points.append({"threshold": c["params"]["pv.sigma"], "cell": i, "twin_cell": twin,
                           "faults": d["faults"], "detected": d["detected"], "detection_rate": d["rate"],
                           "detection_ci95": d["ci95"], "late_rate": d["late"]["rate"], "late_ci95": d["late"]["ci95"],
                           "delay_steps": d["delay_steps"], "false_alarm_trials": f["detection"]["false_alarm_trials"],
                           "trials": f["trials"], "false_alarm_rate": f["detection"]["false_alarm_rate"],
                           "false_alarm_ci95": f["detection"]["false_alarm_ci95"]})
        xy = sorted((p["false_alarm_rate"], p["detection_rate"]) for p in points)
        xy = [(0.0, 0.0)] + xy + [(1.0, 1.0)]
        auc = sum((xy[k][0] - xy[k - 1][0]) * 0.5 * (xy[k][1] + xy[k - 1][1]) for k in range(1, len(xy)))
        ops = {}
        for name, limit in (("fa_le_1pct", 0.01), ("fa_le_5pct", 0.05)):
            ok = [p for p in points if p["false_alarm_rate"] <= limit]
            best = max(ok, key=lambda p: (p["detection_rate"], -p["false_alarm_rate"])) if ok else None
            ops[name] = None if best is None else {
                "max_false_alarm_rate": limit, **{k: best[k] for k in (
                    "threshold", "cell", "detection_rate", "detection_ci95", "late_rate", "delay_steps",
                    "false_alarm_rate", "false_alarm_ci95")}}
        out.append({"detector": "threshold", "threshold_key": "pv.sigma", "params": others,
                    "false_alarms_from": "fault-free twin cells", "points": points, "auc": auc,
                    "operating_points": ops})
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("out_dir", nargs="?", default=os.path.dirname(os.path.abspath(__file__)))
    out_dir = parser.parse_args().out_dir
    rng = random.Random(2023)
    keys = list(GRID)
    cells, lines = [], []
    for index, combo in enumerate(itertools.product(*(GRID[k] for k in keys))):
        params = dict(zip(keys, combo))
        made = [trial(rng, params, index, k, 7) for k in range(TRIALS)]
        lines += [m[0] for m in made]
        cells.append(summarize(params, [m[0] for m in made], [m[1] for m in made]))
    summary = {
        "schema": io.SUMMARY_SCHEMA, "complete": True,
        "meta": {"version": "0.0.0-fixture", "git_commit": "fixture", "compiler": "none",
                 "build_type": "Release", "ceres_version": "2.1.0", "eigen_version": "3.4.0",
                 "threads": 2, "trials": TRIALS * len(cells), "trials_run": TRIALS * len(cells),
                 "trials_resumed": 0, "wall_seconds": 1.0, "trials_per_second": TRIALS * len(cells),
                 "seed": 7, "trials_per_cell": TRIALS, "sweep_hash": HASH, "shard": "0/1", "ranks": 1},
        "sweep": {"name": "tiny_sweep", "scenario": "paper_faults.json", "seed": 7, "trials": TRIALS, "grid": GRID,
                  "random": {"faults[0].magnitude": {"uniform": [0.3, 1.5]},
                             "disturbance.gust.std": {"uniform": [0.0, 0.3]}}},
        "cells": cells,
    }
    summary["roc"] = roc(cells)
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "summary_fixture.json"), "w") as f:
        json.dump(summary, f, indent=1)
    with open(os.path.join(out_dir, "trials_fixture.jsonl"), "w") as f:
        for r in lines:
            f.write(json.dumps(r, separators=(",", ":")) + "\n")


if __name__ == "__main__":
    main()
