#!/usr/bin/python3
"""Compares two directories written by scripts/reference-outputs.sh, timing aside.

    /usr/bin/python3 scripts/compare-outputs.py BEFORE_DIR AFTER_DIR

Every .json and .jsonl file of BEFORE_DIR must exist in AFTER_DIR and be equal after
dropping what measures time or names the build: keys ending in `_us` or `_seconds`,
`timing`, `cpu_time_us`, `solve_time_us`, `trials_per_second`, and in `meta` the build's
provenance (commit, compiler, allocator, versions, threads); a trials line's
`sweep` path is compared by its file name. Exit 0 when all are equal;
otherwise the first differing JSON path of each file and exit 1.
"""
import json
import sys
from pathlib import Path

TIMING_KEYS = {"timing", "cpu_time_us", "solve_time_us", "trials_per_second"}
META_BUILD_KEYS = {"allocator", "build_type", "ceres_version", "compiler", "eigen_version",
                   "git_commit", "nlopt_version", "threads", "version", "ranks"}


def normalise(value, key=""):
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if k in TIMING_KEYS or k.endswith("_us") or k.endswith("_seconds"):
                continue
            if key == "meta" and k in META_BUILD_KEYS:
                continue
            out[k] = normalise(v, k)
        return out
    if isinstance(value, list):
        return [normalise(v, key) for v in value]
    if key == "sweep" and isinstance(value, str):
        return Path(value).name  # the input's path, as the run was started
    return value


def first_difference(a, b, path="$"):
    if type(a) is not type(b):
        return f"{path}: {type(a).__name__} vs {type(b).__name__}"
    if isinstance(a, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f"{path}.{k}: only in {'after' if k not in a else 'before'}"
            d = first_difference(a[k], b[k], f"{path}.{k}")
            if d:
                return d
        return None
    if isinstance(a, list):
        if len(a) != len(b):
            return f"{path}: length {len(a)} vs {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            d = first_difference(x, y, f"{path}[{i}]")
            if d:
                return d
        return None
    return None if a == b else f"{path}: {a!r} vs {b!r}"


def load(path):
    if path.suffix == ".jsonl":
        return [normalise(json.loads(line)) for line in path.read_text().splitlines() if line]
    return normalise(json.loads(path.read_text()))


def main():
    before, after = Path(sys.argv[1]), Path(sys.argv[2])
    files = sorted(p for p in before.iterdir() if p.suffix in (".json", ".jsonl"))
    bad = 0
    for p in files:
        q = after / p.name
        if not q.exists():
            print(f"{p.name}: missing in {after}")
            bad += 1
            continue
        d = first_difference(load(p), load(q))
        if d:
            print(f"{p.name}: {d}")
            bad += 1
    print(f"compare-outputs: {len(files) - bad} of {len(files)} files identical (timing aside)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
