#!/usr/bin/env python3
"""Plot pinarray-shapes' JSON: relative error vs messages per shape (paper Fig. 5(c)-(h)).

Markers: measured on the simulated array; dashed: float64 prediction; dotted: quantized."""
import json
import sys

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt  # noqa: E402

COLORS = {"sequential": "tab:gray", "dct1d": "tab:orange", "dct2d": "tab:red", "mp": "tab:blue",
          "mp2d": "tab:cyan", "omp": "tab:purple", "rbf": "tab:green"}


def main(report_path, png_path):
    with open(report_path) as f:
        rep = json.load(f)
    shapes = list(dict.fromkeys(r["shape"] for r in rep["runs"]))
    cols = 3
    rows = (len(shapes) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 3.8 * rows), squeeze=False)
    for ax, shape in zip(axes.flat, shapes):
        for r in (r for r in rep["runs"] if r["shape"] == shape):
            c = COLORS.get(r["method"], "k")
            k = range(len(r["err_measured"]))
            marker = "^" if r["method"] == "sequential" else "o"
            ax.plot(k, r["err_measured"], marker, color=c, ms=4, label=r["method"])
            ax.plot(range(len(r["err_float"])), r["err_float"], "--", color=c, lw=0.8)
            ax.plot(range(len(r["err_quantized"])), r["err_quantized"], ":", color=c, lw=1.2)
        ax.set_title(shape)
        ax.set_xlabel("number of messages")
        ax.set_ylabel("relative error")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(shapes):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.suptitle("measured (markers) vs predicted: float64 (dashed), quantized (dotted)")
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: plot_shapes.py report.json out.png")
    main(sys.argv[1], sys.argv[2])
