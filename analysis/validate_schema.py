#!/usr/bin/python3
"""Validates usvdmpc outputs against the JSON Schemas in analysis/schemas/.

Each FILE is a JSON document (`usvdmpc.run/2`, `usvdmpc.summary/2`, `usvdmpc.search/1`) or a
JSONL file (trials.jsonl: one `usvdmpc.trial/2` object per line; a search's history: one
`usvdmpc.search_history/1` per line); its `schema` field chooses the schema. Prints one
line per file ("FILE: valid usvdmpc.run/2", "FILE: 120 valid usvdmpc.trial/2 lines") and exits
0 when every file is valid. The first violation is one line on stderr naming the file (and
line), the JSON path and what is wrong, exit status 2. Needs python3-jsonschema (Debian's,
draft 2020-12).

    validate_schema.py results/paper.json results/sigma_sweep_summary.json results/sigma_sweep_trials.jsonl
"""

import json
import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ beside the scripts
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import usvdmpc_io as io  # noqa: E402

SCHEMA_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "schemas")
SCHEMA_FILES = {
    io.RUN_SCHEMA: "usvdmpc.run-2.schema.json",
    io.SUMMARY_SCHEMA: "usvdmpc.summary-2.schema.json",
    io.TRIAL_SCHEMA: "usvdmpc.trial-2.schema.json",
    io.SEARCH_SCHEMA: "usvdmpc.search-1.schema.json",
    io.SEARCH_HISTORY_SCHEMA: "usvdmpc.search_history-1.schema.json",
}


def validators(schema_dir=SCHEMA_DIR):
    try:
        from jsonschema import Draft202012Validator
    except ImportError:
        raise io.InputError("python3-jsonschema is needed (scripts/install-deps.sh installs it)")
    out = {}
    for name, file in SCHEMA_FILES.items():
        path = os.path.join(schema_dir, file)
        schema = io.load_plain_json(path)
        try:
            Draft202012Validator.check_schema(schema)
        except Exception as error:  # a broken schema file is this project's bug, said in one line
            raise io.InputError(f"{path}: not a valid draft 2020-12 schema: {str(error).splitlines()[0]}")
        out[name] = Draft202012Validator(schema)
    return out


def json_path(parts):
    text = ""
    for p in parts:
        text += f"[{p}]" if isinstance(p, int) else (f".{p}" if text else str(p))
    return text or "(document)"


def check(doc, where, checkers):
    """Raises InputError with the first (shallowest) violation of doc."""
    if not isinstance(doc, dict):
        raise io.InputError(f"{where}: expected a JSON object, got {io._kind(doc)}")
    schema = doc.get("schema")
    if schema not in checkers:
        raise io.InputError(f"{where}: {io._schema_problem(doc, tuple(checkers))}")
    # The shallowest violation first; those of a conditional (status-dependent) part after the
    # plain ones, which say more directly what is wrong.
    errors = sorted(checkers[schema].iter_errors(doc),
                    key=lambda e: ("allOf" in e.relative_schema_path, len(e.absolute_path),
                                   list(map(str, e.absolute_path))))
    if errors:
        e = errors[0]
        message = e.message if len(e.message) <= 160 else e.message[:157] + "..."
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise io.InputError(f"{where}: {json_path(e.absolute_path)}: {message}{more}")
    return schema


def validate_file(path, checkers):
    text = io._read_text(path)
    stripped = text.lstrip()
    if path.endswith(".jsonl") or (stripped and "\n" in stripped.strip() and stripped.startswith("{") and
                                   _one_object_per_line(stripped)):
        counts = {}
        for number, line in enumerate(text.splitlines(), start=1):
            if not line.strip():
                continue
            schema = check(io._parse(line, path, number), f"{path}:{number}", checkers)
            counts[schema] = counts.get(schema, 0) + 1
        if not counts:
            raise io.InputError(f"{path}: no lines")
        return f"{path}: " + ", ".join(f"{n} valid {schema} lines" for schema, n in counts.items())
    schema = check(io._parse(text, path), path, checkers)
    return f"{path}: valid {schema}"


def _one_object_per_line(text):
    try:
        json.loads(text)
        return False
    except json.JSONDecodeError:
        return True


def main():
    parser = io.make_parser(__doc__.split("\n")[0], __doc__.split("\n", 1)[1])
    parser.add_argument("files", nargs="+", metavar="FILE", help="run/summary JSON or trials.jsonl files")
    parser.add_argument("--schemas", default=SCHEMA_DIR, metavar="DIR",
                        help="directory of the schema files (default: analysis/schemas)")
    args = parser.parse_args()
    checkers = validators(args.schemas)
    for path in args.files:
        print(validate_file(path, checkers))
    return 0


if __name__ == "__main__":
    io.run_main(main)
