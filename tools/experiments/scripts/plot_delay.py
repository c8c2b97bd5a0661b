#!/usr/bin/env python3
"""Plot pinarray-delay's JSON report: measured delays (markers) and the paper's predictions (dashed)."""
import json
import sys

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt  # noqa: E402


def main(report_path, png_path):
    with open(report_path) as f:
        reports = json.load(f)
    if isinstance(reports, dict):
        reports = [reports]
    fig, axes = plt.subplots(1, len(reports), figsize=(6.4 * len(reports), 4.8), squeeze=False)
    for ax, rep in zip(axes[0], reports):
        pts = rep["points"]
        wave = rep["experiment"] == "wave"
        keys = sorted({(p["method"], p["t_msg_s"]) for p in pts})
        tms = sorted({k[1] for k in keys})
        for method, tm in keys:
            sel = sorted((p for p in pts if p["method"] == method and p["t_msg_s"] == tm),
                         key=lambda p: p["n"])
            shade = 0.35 + 0.65 * (tms.index(tm) + 1) / len(tms)  # darker: larger T_msg
            color = {"broadcast": (0.1, 0.3, shade), "latched": (0.1, shade, 0.3)}.get(
                method, (shade, 0.35, 0.1))
            marker = {"broadcast": "o", "latched": "s"}.get(method, "^")
            label = f"{method} T_msg={tm * 1e3:g} ms"
            ns = [p["n"] for p in sel]
            ax.plot(ns, [p["predicted_s"] * 1e3 for p in sel], "--", color=color, lw=1)
            m = [p for p in sel if p["measured"]]
            ax.errorbar([p["n"] for p in m], [p["tau_s"] * 1e3 for p in m],
                        yerr=[p["tau_std_s"] * 1e3 for p in m], fmt=marker, color=color,
                        ms=5, capsize=2, label=label)
        alphas = ", ".join(f"{a['method']} {a['t_msg_s'] * 1e3:g} ms: {a['alpha']:.3f}"
                           for a in rep.get("alpha", []))
        where = ""
        if rep.get("options", {}).get("backend") == "daemons":
            where = ", one pinarrayd per bus (%d buses max)" % max(p["buses"] for p in pts)
        if wave:
            ax.set_title("traveling wave: first-to-last shaft delay%s\n(alpha %s)" % (where, alphas),
                         fontsize=9)
            if max(p["n"] for p in pts) > 64:
                ax.set_xscale("log", base=2)
        else:
            ax.set_title("binary refresh: first-to-last delay of the computed input" + where,
                         fontsize=9)
        ax.set_xlabel("number of actuators N")
        ax.set_ylabel("time delay tau [ms]")
        ax.set_ylim(bottom=min(0.0, ax.get_ylim()[0]))  # delays from 0: flat looks flat
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png_path, dpi=120)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: plot_delay.py report.json out.png")
    main(sys.argv[1], sys.argv[2])
