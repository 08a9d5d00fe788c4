#!/usr/bin/env python3
"""Lists the names the installed headers (include/usvdmpc/) declare at namespace
scope, each with the files that use it outside its own header and the source
that defines it. A name no other file uses is a candidate to move into its
source file (an anonymous namespace) or into an internal header in src/.

    /usr/bin/python3 scripts/public-surface.py [--unused] [--kinds function,type]

Needs universal-ctags. It matches names as words in code with comments and
string literals removed, so a name shared by two things (an overload, a
member of another class) counts every use: review each candidate by hand.
"""

import argparse
import json
import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# The places a public name may be used from: the library, its optional
# targets, the CLI, the tests with their support and fuzz target, the
# benchmarks.
USER_DIRS = ["include", "src", "cli", "tests", "bench"]
SOURCE_SUFFIXES = (".h", ".cc", ".cpp", ".hpp")
FUNCTION_KINDS = {"prototype", "function"}
TYPE_KINDS = {"struct", "class", "enum", "typedef", "using", "union"}
VARIABLE_KINDS = {"variable"}

_COMMENT_OR_STRING = re.compile(
    r'//[^\n]*|/\*.*?\*/|R"([^(\s]*)\(.*?\)\1"|"(?:\\.|[^"\\\n])*"|\'(?:\\.|[^\'\\\n])*\'',
    re.S)


def code_of(path):
    with open(path, encoding="utf-8", errors="replace") as f:
        text = f.read()
    return _COMMENT_OR_STRING.sub(" ", text)


def ctags(paths):
    out = subprocess.run(
        ["ctags", "--output-format=json", "--fields=+KSsne", "--c++-kinds=+p",
         "--language-force=c++", "-f", "-"] + paths,
        cwd=ROOT, check=True, capture_output=True, text=True).stdout
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")]


def files_under(dirs):
    result = []
    for top in dirs:
        for base, _, names in os.walk(os.path.join(ROOT, top)):
            for name in names:
                if name.endswith(SOURCE_SUFFIXES):
                    result.append(os.path.relpath(os.path.join(base, name), ROOT))
    return sorted(result)


def namespace_scope(tag):
    # usvdmpc and its named sub-namespaces; not members of a class.
    return tag.get("scopeKind", "namespace") == "namespace"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--unused", action="store_true",
                        help="only names no file other than their own header and source uses")
    parser.add_argument("--kinds", default="function,type,variable",
                        help="comma-separated: function, type, variable")
    args = parser.parse_args()
    kinds = set()
    for k in args.kinds.split(","):
        kinds |= {"function": FUNCTION_KINDS, "type": TYPE_KINDS,
                  "variable": VARIABLE_KINDS}[k.strip()]

    headers = [p for p in files_under(["include/usvdmpc"]) if p.endswith(".h")]
    all_files = files_under(USER_DIRS)
    codes = {p: code_of(os.path.join(ROOT, p)) for p in all_files}

    # Where each function is defined (a body at namespace scope).
    definitions = {}
    for tag in ctags([p for p in all_files if p.startswith("src/")]):
        if tag["kind"] == "function" and namespace_scope(tag):
            definitions.setdefault(tag["name"], set()).add(tag["path"])

    symbols = {}
    for tag in ctags(headers):
        if tag["kind"] not in kinds or not namespace_scope(tag):
            continue
        if not tag.get("scope", "").startswith("usvdmpc"):
            continue
        if tag["name"].startswith("__anon"):  # ctags' name for a lambda
            continue
        key = (tag["name"], tag["path"])
        entry = symbols.setdefault(key, {"kind": tag["kind"], "lines": []})
        entry["lines"].append(tag["line"])

    word_cache = {}
    rows = []
    for (name, header), entry in sorted(symbols.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        pattern = word_cache.setdefault(name, re.compile(r"\b%s\b" % re.escape(name)))
        stem = os.path.splitext(os.path.basename(header))[0]
        folder = os.path.basename(os.path.dirname(header))
        home = set(definitions.get(name, set()))
        if not home:  # a type or constant: its source of the same name
            same = "src/%s/%s.cc" % (folder, stem)
            if same in codes:
                home.add(same)
        users = [p for p in all_files
                 if p != header and p not in home and pattern.search(codes[p])]
        if args.unused and users:
            continue
        rows.append((name, entry, header, sorted(home), users))

    for name, entry, header, home, users in rows:
        lines = ",".join(str(n) for n in entry["lines"])
        print("%s  [%s]  %s:%s" % (name, entry["kind"], header, lines))
        print("    defined in: %s" % (", ".join(home) or "(header)"))
        print("    used by:    %s" % (", ".join(users) or "-"))
    print("%d names" % len(rows), file=sys.stderr)


if __name__ == "__main__":
    main()
