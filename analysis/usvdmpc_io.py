#!/usr/bin/python3
"""Loading and validating usvdmpc JSON outputs, and what the plotting scripts share.

The documents are those of SPEC §13: `usvdmpc.run/2` (one simulated scenario, from
`usvdmpc run`) and `usvdmpc.summary/2` (a Monte Carlo sweep, from `usvdmpc sweep`), plus the
optional per-trial `trials.jsonl` of `usvdmpc sweep --trials-out`, one `usvdmpc.trial/2`
object per line, and the `usvdmpc.search/1` result of `usvdmpc search` with its history file
(one `usvdmpc.search_history/1` object per line). Version 1 documents are refused (their fault metrics mean something else:
a detection then included declarations made after the fault had stopped).

Bad input (a missing file, malformed JSON, a wrong `schema`, a field of the wrong type) raises
`InputError`; `run_main` turns it into one line on stderr and exit status 2, never a traceback.
Values the C++ side writes as null (rates without post-verification, a delay that never
happened, a non-finite number) become NaN or are skipped, never an error.
"""

import argparse
import json
import math
import os
import sys

RUN_SCHEMA = "usvdmpc.run/2"
SUMMARY_SCHEMA = "usvdmpc.summary/2"
TRIAL_SCHEMA = "usvdmpc.trial/2"
SEARCH_SCHEMA = "usvdmpc.search/1"
SEARCH_HISTORY_SCHEMA = "usvdmpc.search_history/1"

# The paper's names (§5.2): Algorithm 1 is the proposed one, 2 the decentralized baseline,
# 3 the DMPC of reference [40] without post-verification.
ALGORITHMS = {
    "dmpc_pv": ("Algorithm 1", "DMPC with post-verification"),
    "decentralized": ("Algorithm 2", "decentralized MPC"),
    "dmpc_no_pv": ("Algorithm 3", "DMPC without post-verification"),
}
ALGORITHM_ORDER = ["dmpc_pv", "decentralized", "dmpc_no_pv"]

DPI = 150
Z95 = 1.959963984540054


class InputError(Exception):
    """Bad input: reported as one line on stderr, exit status 2."""


# ---------------------------------------------------------------------------------------------
# Command-line plumbing


def run_main(main):
    """Runs main(); bad input → one line on stderr and exit 2, without a traceback."""
    prog = os.path.basename(sys.argv[0])
    try:
        status = main()
    except InputError as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        sys.exit(130)
    except BrokenPipeError:
        sys.exit(1)
    sys.exit(status or 0)


def make_parser(description, epilog=None):
    return argparse.ArgumentParser(
        description=description,
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def ensure_dir(path):
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as error:
        raise InputError(f"{path}: cannot create the output directory: {error.strerror}")
    return path


def warn(message):
    print(f"{os.path.basename(sys.argv[0])}: warning: {message}", file=sys.stderr)


# ---------------------------------------------------------------------------------------------
# Loading


def _read_text(path):
    try:
        with open(path, "r", encoding="utf-8") as f:
            return f.read()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file")
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, not a JSON file")
    except PermissionError:
        raise InputError(f"{path}: permission denied")
    except UnicodeDecodeError as error:
        raise InputError(f"{path}: not UTF-8 text (byte {error.start})")
    except OSError as error:
        raise InputError(f"{path}: cannot read: {error.strerror}")


def _parse(text, path, line=None):
    where = f"{path}:{line}" if line is not None else path
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        at = f"column {error.colno}" if line is not None else f"line {error.lineno} column {error.colno}"
        raise InputError(f"{where}: malformed JSON at {at}: {error.msg}")
    except RecursionError:
        raise InputError(f"{where}: malformed JSON: nested too deeply")


def load_json(path, schemas):
    """Parses path and checks its `schema` is one of schemas (a string or a tuple)."""
    if isinstance(schemas, str):
        schemas = (schemas,)
    doc = _parse(_read_text(path), path)
    if not isinstance(doc, dict):
        raise InputError(f"{path}: expected a JSON object with \"schema\" "
                         f"{' or '.join(map(repr, schemas))}, got {_kind(doc)}")
    schema = doc.get("schema")
    if schema not in schemas:
        raise InputError(f"{path}: {_schema_problem(doc, schemas)}")
    return doc


def _schema_problem(doc, schemas, where="schema"):
    """'schema: 'usvdmpc.run/1', expected 'usvdmpc.run/2' (...)' for a document of the wrong kind
    or version."""
    expected = " or ".join(map(repr, schemas))
    if "schema" not in doc:
        return f"no \"schema\" field, expected {expected}"
    schema = doc.get("schema")
    text = f"schema {schema!r}, expected {expected}"
    if isinstance(schema, str) and "/" in schema and any(
            isinstance(x, str) and x.split("/")[0] == schema.split("/")[0] for x in schemas):
        text += " (an older or newer usvdmpc wrote it: re-run the CLI of this version)"
    return text


def load_plain_json(path):
    """A JSON file without a `schema` (e.g. Google Benchmark output)."""
    return _parse(_read_text(path), path)


# The unit of lengths in the labels: "L" (the paper's abstract unit) or the
# document's own (`length_unit` of a run, of a summary's cells: "m" for
# CyberShip II). Set when a document is loaded, so the figures and tables
# drawn from it say its unit.
_UNIT = ["L"]


def set_unit(unit):
    _UNIT[0] = unit if isinstance(unit, str) and unit else "L"


def unit():
    """The length unit of the document being drawn ("L", "m")."""
    return _UNIT[0]


def use_units_of(doc):
    """Label lengths in the unit of `doc` (a run, or a summary whose cells share one unit), so a
    report drawing documents of different units labels each in its own."""
    if isinstance(doc.get("cells"), list):
        units = {c.get("length_unit") for c in doc["cells"] if isinstance(c, dict)}
        set_unit(units.pop() if len(units) == 1 else "L")
    else:
        set_unit(doc.get("length_unit"))


def load_run(path):
    doc = load_json(path, RUN_SCHEMA)
    _validate_run(doc, path)
    doc["_path"] = path
    set_unit(doc.get("length_unit"))
    return doc


def load_summary(path):
    doc = load_json(path, SUMMARY_SCHEMA)
    _validate_summary(doc, path)
    doc["_path"] = path
    units = {c.get("length_unit") for c in doc.get("cells", []) if isinstance(c, dict)}
    set_unit(units.pop() if len(units) == 1 else "L")
    return doc


def load_search(path):
    """A usvdmpc.search/1 result and its history lines (the file it names, beside it):
    returns (result, {"optimizer": [...], "random": [...]}), each list in evaluation order."""
    doc = load_json(path, SEARCH_SCHEMA)
    c = _Checker(path)
    c.get(doc, "objective", "", "object")
    for key in ("score", "sense"):
        c.get(doc["objective"], key, "objective", "string")
    for method in ("optimizer", "random"):
        c.get(doc, method, "", "object")
        c.get(doc[method], "evaluations", method, "int")
    name = c.get(doc, "history_file", "", "string")
    history_path = os.path.join(os.path.dirname(os.path.abspath(path)), name)
    text = _read_text(history_path)
    history = {"optimizer": [], "random": []}
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        rec = _parse(line, history_path, number)
        where = f"{history_path}:{number}"
        if not isinstance(rec, dict) or rec.get("schema") != SEARCH_HISTORY_SCHEMA:
            raise InputError(f"{where}: {_schema_problem(rec if isinstance(rec, dict) else {}, (SEARCH_HISTORY_SCHEMA,))}")
        h = _Checker(where)
        method = h.get(rec, "method", "", "string")
        if method not in history:
            h.fail("method", f"expected 'optimizer' or 'random', got {method!r}")
        h.get(rec, "evaluation", "", "int")
        h.get(rec, "trials", "", "int")
        h.get(rec, "best_score", "", "number", nullable=True)
        h.get(rec, "score", "", "number", nullable=True)
        history[method].append(rec)
    for method, lines in history.items():
        if len(lines) != doc[method]["evaluations"]:
            raise InputError(f"{history_path}: {len(lines)} {method} lines, but {path} says "
                             f"{doc[method]['evaluations']} evaluations")
    doc["_path"] = path
    return doc, history


def load_trials(path):
    """The usvdmpc.trial/2 lines of a trials.jsonl, each a JSON object; blank lines are skipped.
    Each record gets `_line` (its 1-based line number). Lines of trials that did not complete
    (status `invalid`/`failed`) have `metrics` null: callers skip them."""
    text = _read_text(path)
    trials = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        record = _parse(line, path, number)
        if not isinstance(record, dict):
            raise InputError(f"{path}:{number}: expected a JSON object per line, got {_kind(record)}")
        if record.get("schema") != TRIAL_SCHEMA:
            raise InputError(f"{path}:{number}: {_schema_problem(record, (TRIAL_SCHEMA,))}")
        _validate_trial(record, f"{path}:{number}")
        record["_line"] = number
        trials.append(record)
    if not trials:
        raise InputError(f"{path}: no trial records")
    return trials


def completed(record):
    """The metrics of a trial record that ran to the end, else None."""
    m = record.get("metrics")
    return m if record.get("status") == "completed" and isinstance(m, dict) else None


# ---------------------------------------------------------------------------------------------
# Validation: only what the scripts use, so that a later field added by the C++ side never
# breaks them, and a wrong one gives a message naming its JSON path.


def _kind(value):
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "an array"
    return "an object"


class _Checker:
    def __init__(self, path):
        self.path = path

    def fail(self, where, message):
        raise InputError(f"{self.path}: {where}: {message}")

    def get(self, obj, key, where, kinds, optional=False, nullable=False):
        name = f"{where}.{key}" if where else key
        if key not in obj:
            if optional:
                return None
            self.fail(name, "missing")
        value = obj[key]
        if value is None and (nullable or optional):
            return None
        self.expect(value, kinds, name)
        return value

    def expect(self, value, kinds, where):
        ok = {
            "object": isinstance(value, dict),
            "array": isinstance(value, list),
            "string": isinstance(value, str),
            "bool": isinstance(value, bool),
            "number": isinstance(value, (int, float)) and not isinstance(value, bool),
            "int": isinstance(value, int) and not isinstance(value, bool),
            "null": value is None,
        }
        if not any(ok[k] for k in kinds.split("|")):
            self.fail(where, f"expected {kinds.replace('|', ' or ')}, got {_kind(value)}")

    def vectors(self, rows, length, where, width=None):
        """rows: an array of `length` arrays of `width` numbers (null allowed for non-finite)."""
        if len(rows) != length:
            self.fail(where, f"has {len(rows)} entries, expected {length} (one per step)")
        for t, row in enumerate(rows):
            if width is None:
                if not (row is None or isinstance(row, (int, float))) or isinstance(row, bool):
                    self.fail(f"{where}[{t}]", f"expected a number, got {_kind(row)}")
                continue
            if not isinstance(row, list) or len(row) != width:
                self.fail(f"{where}[{t}]", f"expected an array of {width} numbers, got "
                          f"{_kind(row) if not isinstance(row, list) else f'{len(row)} entries'}")
            for value in row:
                if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
                    self.fail(f"{where}[{t}]", f"expected numbers, got {_kind(value)}")


def _validate_metrics(c, m, where, faults_len=None):
    """The §11 metrics of one trial (run documents and trials lines)."""
    # converged_step is null when the formation never converged, false_alarms
    # without post-verification.
    for key in ("converged_step", "longest_excursion", "false_alarms", "isolated_vessels"):
        c.get(m, key, where, "int", nullable=key in ("converged_step", "false_alarms"))
    for key in ("final_formation_error", "peak_formation_error", "rms_formation_error"):
        c.get(m, key, where, "number", nullable=True)
    for key in ("success", "diverged", "unrecovered", "post_verification"):
        c.get(m, key, where, "bool")
    for i, x in enumerate(c.get(m, "excursions", where, "array")):
        w = f"{where}.excursions[{i}]"
        c.expect(x, "object", w)
        c.get(x, "start", w, "int")
        c.get(x, "length", w, "int", nullable=True)
        c.get(x, "peak_formation_error", w, "number", nullable=True)
    faults = c.get(m, "faults", where, "array")
    if faults_len is not None and len(faults) != faults_len:
        c.fail(f"{where}.faults", f"has {len(faults)} entries but the scenario has {faults_len} faults")
    for i, f in enumerate(faults):
        w = f"{where}.faults[{i}]"
        c.expect(f, "object", w)
        for key in ("detected", "detected_late"):
            c.get(f, key, w, "bool", nullable=True)
        for key in ("detection_delay", "late_after_end", "onset", "recovery_steps", "out_of_band_steps"):
            c.get(f, key, w, "int", nullable=True)
        c.get(f, "peak_formation_error", w, "number", nullable=True)
    # Robustness scores: written since their introduction within /2, absent before.
    scores = c.get(m, "scores", where, "object", optional=True)
    if scores is not None:
        for key in ("margin", "stealth_margin", "detection_delay"):
            c.get(scores, key, f"{where}.scores", "number", nullable=True)


def _validate_run(doc, path):
    c = _Checker(path)
    scenario = c.get(doc, "scenario", "", "object")
    c.get(doc, "dt", "", "number")
    c.get(doc, "seed", "", "int")
    c.get(doc, "trial", "", "int")
    vessels = c.get(doc, "vessels", "", "array")
    if not vessels:
        c.fail("vessels", "empty")
    formation = c.get(scenario, "formation", "scenario", "object")
    offsets = c.get(formation, "offsets", "scenario.formation", "array")
    for i, o in enumerate(offsets):
        if not (isinstance(o, list) and len(o) == 2 and all(isinstance(x, (int, float)) for x in o)):
            c.fail(f"scenario.formation.offsets[{i}]", "expected [x, y]")
    if len(offsets) != len(vessels):
        c.fail("vessels", f"{len(vessels)} vessels but {len(offsets)} formation offsets")
    reference = c.get(scenario, "reference", "scenario", "object")
    start = c.get(reference, "start", "scenario.reference", "array")
    if len(start) != 2 or not all(isinstance(x, (int, float)) for x in start):
        c.fail("scenario.reference.start", "expected [x, y]")
    c.get(reference, "heading", "scenario.reference", "number")
    c.get(reference, "speed", "scenario.reference", "number")
    faults = c.get(scenario, "faults", "scenario", "array", optional=True) or []
    for i, f in enumerate(faults):
        w = f"scenario.faults[{i}]"
        c.expect(f, "object", w)
        c.get(f, "type", w, "string")
        c.get(f, "start", w, "int")
        c.get(f, "end", w, "int")
    fe = c.get(doc, "formation_error", "", "array")
    steps = len(fe)
    if steps == 0:
        c.fail("formation_error", "empty")
    c.vectors(fe, steps, "formation_error")
    se = c.get(doc, "shape_error", "", "array", optional=True)
    if se is not None:
        c.vectors(se, steps, "shape_error")
    for i, v in enumerate(vessels):
        w = f"vessels[{i}]"
        c.expect(v, "object", w)
        c.get(v, "id", w, "int")
        c.vectors(c.get(v, "pose", w, "array"), steps, f"{w}.pose", 3)
        for key, width in (("velocity", 3), ("upper_input", 3), ("lower_input", 2), ("lower_output", 3)):
            rows = c.get(v, key, w, "array", optional=True)
            if rows is not None:
                c.vectors(rows, steps, f"{w}.{key}", width)
        residuals = c.get(v, "residuals", w, "array", optional=True)
        if residuals is not None:
            if len(residuals) != steps:
                c.fail(f"{w}.residuals", f"has {len(residuals)} entries, expected {steps}")
            for t, entries in enumerate(residuals):
                c.expect(entries, "array", f"{w}.residuals[{t}]")
                for k, e in enumerate(entries):
                    ew = f"{w}.residuals[{t}][{k}]"
                    c.expect(e, "object", ew)
                    c.get(e, "sender", ew, "int")
                    c.get(e, "r", ew, "number", nullable=True)
    events = c.get(doc, "events", "", "array")
    for i, e in enumerate(events):
        w = f"events[{i}]"
        c.expect(e, "object", w)
        kind = c.get(e, "type", w, "string")
        c.get(e, "step", w, "int")
        if kind in ("link_declared_failed", "backup_activated"):
            c.get(e, "sender", w, "int")
            c.get(e, "receiver", w, "int")
        if kind == "link_declared_failed":
            c.get(e, "residual", w, "number", nullable=True)
            c.get(e, "statistic", w, "number", nullable=True)
        if kind in ("fault_start", "fault_end"):
            c.get(e, "fault", w, "int")
        if kind in ("isolated", "solver_failure"):
            c.get(e, "vessel", w, "int")
    metrics = c.get(doc, "metrics", "", "object")
    _validate_metrics(c, metrics, "metrics", len(faults))
    solver = c.get(doc, "solver", "", "object", optional=True)
    if solver is not None:
        for layer in ("upper", "lower"):
            s = c.get(solver, layer, "solver", "object", optional=True)
            if s is None:
                continue
            w = f"solver.{layer}"
            for key in ("count", "failures"):
                c.get(s, key, w, "int", optional=True)
            for key in ("mean_us", "p50_us", "p95_us", "p99_us", "max_us", "mean_iterations"):
                c.get(s, key, w, "number", optional=True, nullable=True)
    timing = c.get(doc, "timing", "", "object", optional=True)
    if timing is not None:
        for key in ("cpu_us", "wall_us", "preempted_fraction"):
            c.get(timing, key, "timing", "number", optional=True, nullable=True)
        for key in ("step_cpu_us", "step_preempted_us"):
            _stats(c, timing, "timing", key)


def _validate_trial(rec, where):
    c = _Checker(where)
    c.get(rec, "cell", "", "int")
    c.get(rec, "trial", "", "int")
    c.get(rec, "seed", "", "int")
    c.get(rec, "params", "", "object")
    c.get(rec, "draws", "", "object")
    status = c.get(rec, "status", "", "string")
    if status not in ("completed", "invalid", "failed"):
        c.fail("status", f"expected completed, invalid or failed, got {status!r}")
    metrics = c.get(rec, "metrics", "", "object", nullable=True)
    if status == "completed":
        if metrics is None:
            c.fail("metrics", "null for a completed trial")
        _validate_metrics(c, metrics, "metrics")


def _rate_block(c, obj, where, key, count=True):
    """{count, rate, ci95}, each nullable."""
    b = c.get(obj, key, where, "object")
    w = f"{where}.{key}"
    if count:
        c.get(b, "count", w, "int", nullable=True)
    c.get(b, "rate", w, "number", nullable=True)
    _ci(c, b, w, "ci95")
    return b


def _validate_summary(doc, path):
    c = _Checker(path)
    c.get(doc, "complete", "", "bool")
    cells = c.get(doc, "cells", "", "array")
    if not cells:
        c.fail("cells", "empty: nothing to plot")
    for i, cell in enumerate(cells):
        w = f"cells[{i}]"
        c.expect(cell, "object", w)
        c.get(cell, "params", w, "object")
        c.get(cell, "trials", w, "int")
        c.get(cell, "detector", w, "string", nullable=True)
        c.get(cell, "faults_per_trial", w, "int")
        _rate_block(c, cell, w, "success")
        _rate_block(c, cell, w, "isolated")
        det = c.get(cell, "detection", w, "object")
        dw = f"{w}.detection"
        c.get(det, "faults", dw, "int")
        for key in ("detected", "false_alarm_trials", "false_alarms"):
            c.get(det, key, dw, "int", optional=True, nullable=True)
        for key in ("rate", "false_alarm_rate"):
            c.get(det, key, dw, "number", nullable=True)
        _ci(c, det, dw, "ci95")
        _ci(c, det, dw, "false_alarm_ci95")
        _rate_block(c, det, dw, "late")
        _stats(c, det, dw, "delay_steps")
        _stats(c, det, dw, "late_after_end_steps")
        _stats(c, cell, w, "recovery_steps")
        _stats(c, cell, w, "out_of_band_steps")
        ex = c.get(cell, "excursions", w, "object")
        c.get(ex, "trials", f"{w}.excursions", "int")
        c.get(ex, "unrecovered_trials", f"{w}.excursions", "int")
        _stats(c, ex, f"{w}.excursions", "longest")
        fe = c.get(cell, "formation_error", w, "object")
        for key in ("peak", "final", "rms"):
            _stats(c, fe, f"{w}.formation_error", key)
        st = c.get(cell, "solve_time_us", w, "object")
        for layer in ("upper", "lower"):
            _stats(c, st, f"{w}.solve_time_us", layer)
        cpu = c.get(cell, "cpu_time_us", w, "object")
        for key in ("per_step", "preempted_us_per_step"):
            _stats(c, cpu, f"{w}.cpu_time_us", key)
        c.get(cpu, "preempted_fraction", f"{w}.cpu_time_us", "number", nullable=True)
    roc = c.get(doc, "roc", "", "array")
    for i, curve in enumerate(roc):
        w = f"roc[{i}]"
        c.expect(curve, "object", w)
        c.get(curve, "detector", w, "string")
        c.get(curve, "threshold_key", w, "string")
        c.get(curve, "params", w, "object")
        c.get(curve, "auc", w, "number", nullable=True)
        c.get(curve, "false_alarms_from", w, "string")
        for j, p in enumerate(c.get(curve, "points", w, "array")):
            pw = f"{w}.points[{j}]"
            c.expect(p, "object", pw)
            c.get(p, "threshold", pw, "number")
            c.get(p, "cell", pw, "int")
            c.get(p, "twin_cell", pw, "int", nullable=True)
            for key in ("detection_rate", "false_alarm_rate", "late_rate"):
                c.get(p, key, pw, "number", nullable=True)
            for key in ("detection_ci95", "false_alarm_ci95", "late_ci95"):
                _ci(c, p, pw, key)
            _stats(c, p, pw, "delay_steps")
        ops = c.get(curve, "operating_points", w, "object")
        for key in ("fa_le_1pct", "fa_le_5pct"):
            op = c.get(ops, key, f"{w}.operating_points", "object", nullable=True)
            if op is not None:
                ow = f"{w}.operating_points.{key}"
                c.get(op, "threshold", ow, "number")
                c.get(op, "cell", ow, "int")
                c.get(op, "detection_rate", ow, "number", nullable=True)
                _ci(c, op, ow, "detection_ci95")
    sweep = c.get(doc, "sweep", "", "object", optional=True)
    if sweep is not None:
        c.get(sweep, "grid", "sweep", "object|array", optional=True)
    c.get(doc, "meta", "", "object", optional=True)


def _ci(c, obj, where, key):
    ci = c.get(obj, key, where, "array", optional=True, nullable=True)
    if ci is not None and (len(ci) != 2 or not all(
            x is None or (isinstance(x, (int, float)) and not isinstance(x, bool)) for x in ci)):
        c.fail(f"{where}.{key}", "expected [lo, hi]")


def _stats(c, obj, where, key):
    s = c.get(obj, key, where, "object", optional=True, nullable=True)
    if s is None:
        return
    for k, v in s.items():
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
            c.fail(f"{where}.{key}.{k}", f"expected a number or null, got {_kind(v)}")


# ---------------------------------------------------------------------------------------------
# Values


def num(value):
    """A JSON number or null as a float (null → NaN)."""
    if value is None or isinstance(value, bool):
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def finite(value):
    return value is not None and not isinstance(value, bool) and isinstance(value, (int, float)) \
        and math.isfinite(value)


def dig(obj, *keys):
    """obj[k1][k2]... or None where any level is missing or null."""
    for key in keys:
        if isinstance(obj, dict):
            obj = obj.get(key)
        elif isinstance(obj, list) and isinstance(key, int) and -len(obj) <= key < len(obj):
            obj = obj[key]
        else:
            return None
        if obj is None:
            return None
    return obj


def wilson(successes, n, z=Z95):
    """Wilson score interval (lo, hi) for successes/n; None when n = 0."""
    if not n:
        return None
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def bootstrap_mean_ci(values, resamples=10000, seed=20230113, level=0.95):
    """Percentile bootstrap interval (lo, hi) of the mean of values (seeded: the same numbers give
    the same interval); None for fewer than two values."""
    import numpy as np
    x = np.asarray([v for v in values if finite(v)], dtype=float)
    if x.size < 2:
        return None
    rng = np.random.default_rng(seed)
    block = max(1, min(resamples, 4_000_000 // x.size))
    means = np.concatenate([x[rng.integers(0, x.size, size=(min(block, resamples - i), x.size))].mean(axis=1)
                            for i in range(0, resamples, block)])
    a = (1.0 - level) / 2.0
    return float(np.quantile(means, a)), float(np.quantile(means, 1.0 - a))


def fmt_ci(ci, digits=3):
    if not ci or ci[0] is None or ci[1] is None:
        return ""
    return f" [{fmt(ci[0], digits)}, {fmt(ci[1], digits)}]"


def fmt(value, digits=3, unit=""):
    """A number for a table: '—' for null/NaN."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return f"{value}{unit}"
    if value != 0 and (abs(value) < 10 ** -(digits) or abs(value) >= 10 ** 6):
        return f"{value:.{max(digits - 1, 1)}e}{unit}"
    return f"{value:.{digits}g}{unit}"


def fmt_rate(rate, ci=None):
    if rate is None or (isinstance(rate, float) and not math.isfinite(rate)):
        return "—"
    text = f"{100 * rate:.1f}%"
    if ci and ci[0] is not None and ci[1] is not None:
        text += f" [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]"
    return text


def algorithm_label(name, long=False):
    if name in ALGORITHMS:
        number, description = ALGORITHMS[name]
        return f"{number} ({name}{', ' + description if long else ''})"
    return str(name)


def arrow(sender, receiver):
    return f"{sender}→{receiver}"


def fault_label(fault, index=None):
    kind = fault.get("type", "?")
    if "link" in fault and isinstance(fault["link"], list) and len(fault["link"]) == 2:
        target = f"link {arrow(*fault['link'])}"
    elif "agent" in fault:
        target = f"USV {fault['agent']}"
    else:
        target = "?"
    text = f"{kind} on {target}, steps [{fault.get('start')}, {fault.get('end')})"
    if finite(fault.get("magnitude")):
        text += f", magnitude {fmt(fault['magnitude'])}"
    if index is not None:
        text = f"fault {index}: " + text
    return text


def fault_short(fault, index=None):
    """'fault 0: bias 2→4 [17, 30)'."""
    if isinstance(fault.get("link"), list) and len(fault["link"]) == 2:
        target = arrow(*fault["link"])
    else:
        target = f"USV {fault.get('agent', '?')}"
    text = f"{fault.get('type', '?')} {target} [{fault.get('start')}, {fault.get('end')})"
    return f"fault {index}: {text}" if index is not None else text


def value_label(key, value):
    """A short label for one grid value (numbers, strings, or whole objects such as a faults list)."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        return fmt(value, 4)
    if isinstance(value, str):
        return value
    if value is None:
        return "null"
    if key.split(".")[-1].startswith("faults") and isinstance(value, list):
        if not value:
            return "no fault"
        return "; ".join(fault_short(f) if isinstance(f, dict) else str(f) for f in value)
    text = json.dumps(value, separators=(",", ":"), sort_keys=True)
    return text if len(text) <= 40 else text[:37] + "..."


def key_label(key):
    names = {
        "pv.sigma": f"detection threshold σ ({unit()})",
        "horizon.np": "prediction horizon N_p (steps)",
        "horizon.nc": "control horizon N_c (steps)",
        "algorithm": "algorithm",
        "disturbance.current.speed": f"current speed ({unit()}/s)",
        "disturbance.gust.std": f"gust std ({unit()}/s)",
        "pv.detector": "detector",
        "pv.cusum.threshold": f"CUSUM threshold h ({unit()})",
        "pv.cusum.drift": f"CUSUM drift ν ({unit()})",
        "pv.window.threshold": f"window-sum threshold ({unit()}²)",
        "pv.window.length": "window length (steps)",
        "faults": "faults",
    }
    if key in names:
        return names[key]
    if key.endswith(".start") or key.endswith(".end"):
        return f"{key} (step)"
    return key


def hashable(value):
    if isinstance(value, (list, dict)):
        return json.dumps(value, sort_keys=True)
    return value


# ---------------------------------------------------------------------------------------------
# Geometry of a run


def steps_of(run):
    return len(run["formation_error"])


def vessel_array(vessel, key, width, steps):
    import numpy as np
    rows = vessel.get(key)
    if rows is None:
        return np.full((steps, width), np.nan)
    return np.array([[num(x) for x in row] for row in rows], dtype=float).reshape(steps, width)


def reference_frame(run):
    """(centres T×2, heading θ, R(θ)): the leader's reference point at each step."""
    import numpy as np
    ref = run["scenario"]["reference"]
    theta = float(ref["heading"])
    direction = np.array([math.cos(theta), math.sin(theta)])
    t = np.arange(steps_of(run))
    centres = np.array(ref["start"], dtype=float)[None, :] + \
        float(ref["speed"]) * float(run["dt"]) * t[:, None] * direction[None, :]
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    return centres, theta, rot


def desired_positions(run):
    """T×N×2: each vessel's true desired slot position p*ᵢ(t) (SPEC §11)."""
    import numpy as np
    centres, _, rot = reference_frame(run)
    offsets = np.array(run["scenario"]["formation"]["offsets"], dtype=float)
    return centres[:, None, :] + (offsets @ rot.T)[None, :, :]


def fault_windows(run):
    faults = run["scenario"].get("faults") or []
    return [(i, f, int(f["start"]), int(f["end"])) for i, f in enumerate(faults)]


def faulty_receivers(fault, run):
    """The vessels that receive corrupted messages from a fault (link receiver, or every
    neighbour of a compromised vessel)."""
    if isinstance(fault.get("link"), list) and len(fault["link"]) == 2:
        return [fault["link"][1]]
    if fault.get("type") == "compromised" and "agent" in fault:
        edges = dig(run, "scenario", "topology", "edges") or []
        backups = dig(run, "scenario", "topology", "backups") or {}
        out = [e[1] for e in edges if e[0] == fault["agent"]]
        out += [int(r) for r, senders in backups.items() if fault["agent"] in senders]
        return sorted(set(out))
    if "agent" in fault:
        return [fault["agent"]]
    return []


def run_tag(run):
    sc = run["scenario"]
    parts = [str(sc.get("name", "run")), str(sc.get("algorithm", "algorithm"))]
    if sc.get("plant", "kinematic") != "kinematic":
        parts.append(str(sc["plant"]))
    return safe_name("_".join(parts))


def safe_name(text):
    out = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in str(text))
    while "__" in out:
        out = out.replace("__", "_")
    return out.strip("_") or "x"


# ---------------------------------------------------------------------------------------------
# Figures


class Figure:
    """A written figure: its path, a one-line title and a caption saying what it shows."""

    def __init__(self, path, title, caption, facts=None):
        self.path = path
        self.title = title
        self.caption = caption
        self.facts = facts or []  # sentences worth repeating in a report's key results

    def __repr__(self):
        return f"Figure({self.path!r})"


def pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    plt.rcParams.update({
        "figure.dpi": DPI,
        "savefig.dpi": DPI,
        "axes.grid": True,
        "grid.alpha": 0.3,
        "axes.titlesize": 11,
        "axes.labelsize": 10,
        "legend.fontsize": 8,
        "xtick.labelsize": 9,
        "ytick.labelsize": 9,
        "figure.titlesize": 13,
    })
    return plt


def save(fig, out_dir, name):
    plt = pyplot()
    path = os.path.join(out_dir, name)
    try:
        fig.savefig(path, dpi=DPI, bbox_inches="tight", pad_inches=0.15)
    except OSError as error:
        plt.close(fig)
        raise InputError(f"{path}: cannot write: {error.strerror}")
    plt.close(fig)
    return path


# Up to this many vessels each gets a colour of its own and a legend entry;
# a larger fleet is drawn with a colour map over the vessel id and a colour
# bar, so that nothing repeats and no legend covers the data.
MANY_VESSELS = 10


def vessel_colors(n):
    plt = pyplot()
    if n <= MANY_VESSELS:
        cmap = plt.get_cmap("tab10")
        return [cmap(i % 10) for i in range(n)]
    cmap = plt.get_cmap("viridis")
    return [cmap(0.92 * i / max(n - 1, 1)) for i in range(n)]


def vessel_label(vessel_id, n):
    """A legend label for a vessel's line, or None in a large fleet (the colour bar names it)."""
    return vessel_name(vessel_id) if n <= MANY_VESSELS else None


def vessel_colorbar(fig, axes, n, cax=None):
    """A colour bar of vessel ids beside `axes` (or in `cax`) when the fleet is large; False
    otherwise."""
    if n <= MANY_VESSELS:
        return False
    plt = pyplot()
    import matplotlib as mpl
    norm = mpl.colors.Normalize(vmin=1, vmax=1 + (n - 1) / 0.92)
    mappable = mpl.cm.ScalarMappable(norm=norm, cmap=plt.get_cmap("viridis"))
    if cax is not None:
        bar = fig.colorbar(mappable, cax=cax)
    else:
        bar = fig.colorbar(mappable, ax=axes, fraction=0.03, pad=0.01)
    bar.set_label(f"vessel id (1 = leader, {n} vessels)")
    bar.set_ticks([1] + [t for t in range(5, n + 1, 5)])
    return True


def vessel_name(vessel_id):
    return f"USV {vessel_id}" + (" (leader)" if vessel_id == 1 else "")


FAULT_COLOR = "#d62728"
EVENT_STYLES = {
    "link_declared_failed": dict(color="#d62728", linestyle="--", linewidth=1.2),
    "backup_activated": dict(color="#2ca02c", linestyle=":", linewidth=1.6),
    "isolated": dict(color="#9467bd", linestyle="-.", linewidth=1.2),
    "solver_failure": dict(color="black", linestyle=(0, (1, 3)), linewidth=1.0),
}
EVENT_NAMES = {
    "link_declared_failed": "link declared failed",
    "backup_activated": "backup link activated",
    "isolated": "vessel isolated",
    "solver_failure": "solver failure",
}


def shade_faults(ax, run, label=True):
    """Shades each fault window [start, end) (a step t covers [t − ½, t + ½))."""
    for i, fault, start, end in fault_windows(run):
        ax.axvspan(start - 0.5, end - 0.5, color=FAULT_COLOR, alpha=0.08 + 0.05 * (i % 2),
                   label=(f"fault window: {fault_short(fault, i)}" if label else None), zorder=0)


def mark_events(ax, run, label=True, annotate=False):
    """Vertical lines at the post-verification events; one legend entry per event type."""
    seen = set()
    for e in run.get("events") or []:
        style = EVENT_STYLES.get(e["type"])
        if style is None:
            continue
        name = EVENT_NAMES[e["type"]]
        ax.axvline(e["step"], label=(name if label and name not in seen else None), **style)
        seen.add(name)
        if annotate and e["type"] in ("link_declared_failed", "backup_activated"):
            text = arrow(e.get("sender", "?"), e.get("receiver", "?"))
            ax.annotate(text, xy=(e["step"], 1.0), xycoords=("data", "axes fraction"),
                        xytext=(3, -12 if e["type"] == "link_declared_failed" else -24),
                        textcoords="offset points", fontsize=7, color=style["color"])


def event_summary(run, short=False):
    """Human-readable lines for the post-verification events of a run."""
    lines = []
    for e in run.get("events") or []:
        t = e["type"]
        if short:
            text = {"link_declared_failed": f"{arrow(e.get('sender'), e.get('receiver'))} declared failed",
                    "backup_activated": f"backup {arrow(e.get('sender'), e.get('receiver'))} active",
                    "isolated": f"USV {e.get('vessel')} isolated",
                    "solver_failure": f"USV {e.get('vessel')} {e.get('layer')} solver failed"}.get(t)
            if text:
                lines.append(f"t={e['step']}: {text}")
            continue
        if t == "link_declared_failed":
            why = (f"r = {fmt(e.get('residual'))} {unit()}, detector statistic {fmt(e.get('statistic'))}"
                   if finite(e.get("residual")) else "messages missing")
            lines.append(f"step {e['step']}: link {arrow(e.get('sender'), e.get('receiver'))} declared "
                         f"failed ({why})")
        elif t == "backup_activated":
            lines.append(f"step {e['step']}: backup {arrow(e.get('sender'), e.get('receiver'))} activated")
        elif t == "isolated":
            lines.append(f"step {e['step']}: USV {e.get('vessel')} isolated")
        elif t == "solver_failure":
            lines.append(f"step {e['step']}: solver failure, USV {e.get('vessel')}, {e.get('layer')} layer")
    return lines


def convex_hull(points):
    """Monotone-chain convex hull of 2-D points (k×2), counter-clockwise."""
    pts = sorted(set(map(tuple, points)))
    if len(pts) <= 2:
        return pts

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def nice_log_ticks(ax, which="y"):
    """Labels a log axis at 1-2-5 values within its limits (plain numbers, not only decades)."""
    import matplotlib.ticker as ticker
    lo, hi = (ax.get_ylim() if which == "y" else ax.get_xlim())
    if not (lo > 0 and hi > lo) or hi / lo > 1e6:
        return
    ticks = []
    for e in range(int(math.floor(math.log10(lo))), int(math.ceil(math.log10(hi))) + 1):
        for m in (1, 2, 5):
            v = m * 10.0 ** e
            if lo <= v <= hi:
                ticks.append(v)
    if len(ticks) < 2:
        return
    axis = ax.yaxis if which == "y" else ax.xaxis
    axis.set_major_locator(ticker.FixedLocator(ticks))
    axis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(ticker.NullFormatter())
