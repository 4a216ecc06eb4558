#!/usr/bin/env python3
"""Plot of reports/bench/cost_curve.csv: per-subject time and peak RSS against
the cohort size, per command (matplotlib).

Usage: python analyses/bench/cost_curve_plot.py reports/bench/cost_curve.csv reports/bench/cost_curve.png
"""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

rows = list(csv.DictReader(open(sys.argv[1])))
fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
for cmd in sorted({r["command"] for r in rows}):
    rs = sorted((r for r in rows if r["command"] == cmd), key=lambda r: int(r["subjects"]))
    n = [int(r["subjects"]) for r in rs]
    a.plot(n, [float(r["per_subject_s"]) for r in rs], "o-", label=cmd)
    b.plot(n, [float(r["peak_rss_mib"]) for r in rs], "o-", label=cmd)
for ax in (a, b):
    ax.set_xscale("log", base=2)
    ax.set_xticks([10, 20, 40, 80], ["10", "20", "40", "80"])
    ax.set_xlabel("subjects in the synthetic cohort")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_ylim(bottom=0)
threads = rows[0]["threads"] if rows else "?"
a.set_ylabel("wall time per subject (s)")
b.set_ylabel("peak resident memory (MiB)")
a.set_title(f"cost per subject ({threads} threads)")
b.set_title("peak RSS (GNU time)")
fig.tight_layout()
fig.savefig(sys.argv[2], dpi=120)
