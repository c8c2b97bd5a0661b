"""Draw relative error vs messages for every method of a pinarray-plan JSON report (Fig. 5 style)."""
import json  # report input
import sys  # argv

import matplotlib  # backend selection

matplotlib.use("Agg")  # no display: write the file only
import matplotlib.pyplot as plt  # noqa: E402  plotting


def main() -> int:
    if len(sys.argv) != 3:
        print("usage: plot_errors.py REPORT.json OUT.png", file=sys.stderr)
        return 2
    with open(sys.argv[1]) as f:
        rep = json.load(f)
    shape = rep["shape"]
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    for i, (name, m) in enumerate(rep["methods"].items()):
        c = f"C{i}"
        k = range(len(m["errors"]))
        ax.plot(k, m["errors"], "--", color=c, lw=1, label=f"{name} float64")
        ax.plot(k, m["errors_quantized"], "o", color=c, ms=3.5, label=f"{name} displayed")
    ax.axhline(0.2, color="grey", lw=0.6, ls=":")
    ax.axhline(0.05, color="grey", lw=0.6, ls=":")
    ax.set_xlabel("messages (terms)")
    ax.set_ylabel("relative error ||f - f_K|| / ||f||")
    ax.set_ylim(0, 1.05)
    ax.set_title(f"{shape['name']} {shape['rows']}x{shape['cols']} ({shape['normalization']} normalization)")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(sys.argv[2])
    return 0


if __name__ == "__main__":
    sys.exit(main())
