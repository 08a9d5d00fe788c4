#!/usr/bin/env bash
# The include direction of the library's folders (README, "Layout"): a file
# in include/usvdmpc/F/ or src/F/ includes headers of F and of the folders
# before it only, in the order of USVDMPC_LAYERS in CMakeLists.txt
#   base model layers net agent sim io mc search mpi
# (search and mpi, the optional targets, include neither each other). Also
# checks that the checker itself fails on a tree with one upward include.
#   tests/layering_test.sh CLI SOURCE_DIR BUILD_DIR
set -euo pipefail
src=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

check() {
  /usr/bin/python3 - "$1" <<'PY'
import re, sys
from pathlib import Path
root = Path(sys.argv[1])
cmake = (root / "CMakeLists.txt").read_text()
order = re.search(r"set\(USVDMPC_LAYERS ([a-z ]+)\)", cmake).group(1).split()
rank = {f: i for i, f in enumerate(order)}
peers = {("search", "mpi"), ("mpi", "search")}
inc = re.compile(r'^\s*#\s*include\s+"(?:usvdmpc/)?([a-z_]+)/[A-Za-z0-9_./]+"', re.M)
bad, files = [], 0
for top in (root / "include" / "usvdmpc", root / "src"):
    for folder in sorted(p for p in top.iterdir() if p.is_dir()):
        if folder.name not in rank:
            bad.append(f"{folder.relative_to(root)}: a folder not in USVDMPC_LAYERS")
            continue
        for f in sorted(folder.rglob("*")):
            if f.suffix not in (".h", ".cc", ".in"):
                continue
            files += 1
            for m in inc.finditer(f.read_text()):
                g = m.group(1)
                if g not in rank:
                    continue  # a system header such as <ceres/...> in quotes does not occur
                if rank[g] > rank[folder.name] or (folder.name, g) in peers:
                    bad.append(f"{f.relative_to(root)}: includes {g}/ (above {folder.name}/)")
    for f in sorted(top.glob("*.*")):
        bad.append(f"{f.relative_to(root)}: a file outside the folders")
for b in bad:
    print("layering:", b)
print(f"layering: {files} files, {len(bad)} upward includes or misplaced files")
sys.exit(1 if bad else 0)
PY
}

check "$src"

# The checker must see a planted upward include (the model including the simulation).
mkdir -p "$work/tree"
cp -r "$src/CMakeLists.txt" "$src/include" "$src/src" "$work/tree/"
echo '#include "usvdmpc/sim/simulation.h"' >> "$work/tree/src/model/path.cc"
if check "$work/tree" > "$work/planted.log"; then
  echo "layering_test: the checker passed a tree where model/ includes sim/" >&2
  exit 1
fi
grep -q 'src/model/path.cc: includes sim/' "$work/planted.log"
echo "layering_test: passed (the planted upward include was reported)"
