#!/usr/bin/python3
"""The best score against trials of a worst-case search, for the optimiser and random search.

Reads one or more `usvdmpc.search/1` results (`usvdmpc search … --out RESULT.json`) and the
history file each names beside it (RESULT.history.jsonl), and writes `search_NAME.png`:

  left   the best score so far against the trials spent, the optimiser solid and random
         search dashed, one colour per result (e.g. per seed or per detector), with every
         evaluation's score as a faint dot (the optimiser's global phase and local phase
         are told apart by the dots' marker);
  right  each result's final best score, random search against the optimiser, joined by a
         line: a line going the objective's way (down when minimising) is a search the
         optimiser won.

Results drawn together must share the objective (score and sense). Prints the file it wrote.

    plot_search.py results/search_s1.json results/search_s2.json --out-dir results/figures --name stealthy
"""

import os
import sys

sys.dont_write_bytecode = True  # no __pycache__ beside the scripts
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import usvdmpc_io as io  # noqa: E402

SCORE_LABELS = {
    "margin": "margin = tolerance − max E over the fault's window (L)",
    "stealth_margin": "stealth margin = tolerance − max E before detection (L)",
    "detection_delay": "detection delay (steps, censored at the window)",
}


def label_of(doc, path, labels, i):
    if labels and i < len(labels):
        return labels[i]
    return os.path.splitext(os.path.basename(path))[0]


def plot_search(results, out_dir, name, labels=None):
    """results: [(doc, history)] from io.load_search. Returns [io.Figure]."""
    objective = results[0][0]["objective"]
    for doc, _ in results[1:]:
        if (doc["objective"]["score"], doc["objective"]["sense"]) != (objective["score"], objective["sense"]):
            raise io.InputError(f"{doc['_path']}: objective {doc['objective']['sense']} "
                                f"{doc['objective']['score']} differs from {results[0][0]['_path']}'s "
                                f"{objective['sense']} {objective['score']}: draw them apart")
    plt = io.pyplot()
    fig, (ax, ax_final) = plt.subplots(1, 2, figsize=(13, 5.5), gridspec_kw={"width_ratios": [2.2, 1]})
    cmap = plt.get_cmap("tab10")
    finals = []
    for i, (doc, history) in enumerate(results):
        color = cmap(i % 10)
        label = label_of(doc, doc["_path"], labels, i)
        for method, style in (("optimizer", "-"), ("random", "--")):
            lines = history[method]
            xs = [h["trials"] for h in lines if io.finite(h.get("best_score"))]
            ys = [h["best_score"] for h in lines if io.finite(h.get("best_score"))]
            if xs:
                ax.step(xs, ys, where="post", linestyle=style, color=color, linewidth=1.6,
                        label=f"{label}: {'optimiser' if method == 'optimizer' else 'random search'}")
            for phase, marker in (("global", "o"), ("local", "^"), ("random", ".")):
                px = [h["trials"] for h in lines if h.get("phase") == phase and io.finite(h.get("score"))]
                py = [h["score"] for h in lines if h.get("phase") == phase and io.finite(h.get("score"))]
                if px:
                    ax.scatter(px, py, s=6, marker=marker, color=color, alpha=0.15, linewidths=0)
        best = [doc[m]["best"]["score"] if doc[m]["best"] and io.finite(doc[m]["best"]["score"]) else None
                for m in ("random", "optimizer")]
        finals.append((label, color, best))
    ax.set_xlabel("trials spent")
    ax.set_ylabel(SCORE_LABELS.get(objective["score"], objective["score"]))
    ax.set_title(f"Best score so far ({objective['sense']} {objective['score']}) — {name}")
    ax.legend(loc="best", fontsize=7, ncol=2 if len(results) > 3 else 1)
    for k, (label, color, (rnd, opt)) in enumerate(finals):
        if rnd is None or opt is None:
            continue
        ax_final.plot([0, 1], [rnd, opt], color=color, marker="o", linewidth=1.4)
        ax_final.annotate(label, (0, rnd), xytext=(-6, 0), textcoords="offset points", fontsize=7,
                          va="center", ha="right", color=color)
    ax_final.set_xticks([0, 1])
    ax_final.set_xticklabels(["random search", "optimiser"])
    ax_final.set_xlim(-1.2, 1.3)
    ax_final.set_title("Final best score")
    wins = sum(1 for _, _, (rnd, opt) in finals if rnd is not None and opt is not None and
               (opt < rnd if objective["sense"] == "minimize" else opt > rnd))
    compared = sum(1 for _, _, (rnd, opt) in finals if rnd is not None and opt is not None)
    fig.suptitle(f"Worst-case search: the optimiser beats random search in {wins} of {compared}")
    path = io.save(fig, out_dir, f"search_{name}.png")
    return [io.Figure(path, f"Worst-case search — {name}",
                      f"The best {objective['score']} found so far against the trials spent, by the "
                      f"optimiser (NLopt global then local, solid) and by random search at the same budget "
                      f"(dashed), per result; faint dots are single evaluations. Right: each result's final "
                      f"best, random search against the optimiser ({wins} of {compared} won by the "
                      f"optimiser).")]


def main():
    parser = io.make_parser(__doc__.split("\n")[0], __doc__.split("\n", 1)[1])
    parser.add_argument("results", nargs="+", metavar="RESULT.json", help="usvdmpc.search/1 results")
    parser.add_argument("--out-dir", required=True, help="directory for the PNG file (created)")
    parser.add_argument("--name", default="search", help="name used in the file name (default: search)")
    parser.add_argument("--labels", help="comma-separated labels, one per result (default: file names)")
    args = parser.parse_args()
    results = [io.load_search(path) for path in args.results]
    labels = args.labels.split(",") if args.labels else None
    io.ensure_dir(args.out_dir)
    for figure in plot_search(results, args.out_dir, io.safe_name(args.name), labels):
        print(figure.path)
    return 0


if __name__ == "__main__":
    io.run_main(main)
