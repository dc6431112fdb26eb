#!/usr/bin/env python3
"""Cost-error curves of the contact solvers on the stored hard states, from tools/state-study's JSON.

usage: plot_states.py --out FILE.png [--states A,B] [--solvers X,Y] states-E1.json [states-E2.json ...]

One column per state: the step time (ms, the benchmark's mean over its timed steps) against the
first step's largest grain-velocity error against the state's reference (top) and against the last
step's contact error (bottom), both in units of g h (gravity x time step); a line per solver
through its tolerances, open markers where a solve hit contacts.max_sweeps. An error of 0 (the
Newton solver, which is its own reference) is drawn at the axis' floor.
"""
import argparse
import json
import re
import sys

from gg_plotlib import DPI, plt

FLOOR = 1e-6  # g h: where an error of zero is drawn


def load(files):
    pts = {}  # (state, solver) -> [(step_ms, v_err, c_err, converged)]
    for path in files:
        with open(path) as f:
            for b in json.load(f)["benchmarks"]:
                m = re.match(r"BM_StateSolve/([^/]+)/([^/]+)/", b["name"])
                if not m or "error_occurred" in b or "velocity_error_max_gh" not in b:
                    continue
                pts.setdefault((m.group(1), m.group(2)), []).append(
                    (b["step_ms"], b["velocity_error_max_gh"], b["contact_error_max_gh"], b["converged"] >= 1))
    return pts


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--states", default="")
    ap.add_argument("--solvers", default="")
    ap.add_argument("files", nargs="+")
    a = ap.parse_args()
    pts = load(a.files)
    states = [s for s in a.states.split(",") if s] or sorted({k[0] for k in pts})
    solvers = [v for v in a.solvers.split(",") if v] or sorted({k[1] for k in pts})
    states = [s for s in states if any((s, v) in pts for v in solvers)]
    if not states:
        raise SystemExit("plot_states.py: no BM_StateSolve results with a velocity error in " + " ".join(a.files))
    fig, axes = plt.subplots(2, len(states), figsize=(3.6 * len(states), 6.4), squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for c, s in enumerate(states):
        for row, (idx, label) in enumerate([(1, "velocity error (g h)"), (2, "contact error (g h)")]):
            ax = axes[row][c]
            for k, v in enumerate(solvers):
                p = sorted(pts.get((s, v), []), key=lambda q: -max(q[idx], FLOOR))
                if not p:
                    continue
                x = [max(q[idx], FLOOR) for q in p]
                y = [q[0] for q in p]
                col = colours[k % len(colours)]
                ax.plot(x, y, "-", color=col, label=v if row == 0 else None)
                for xi, yi, q in zip(x, y, p):
                    ax.plot(xi, yi, "o", color=col, mfc=col if q[3] else "white")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(label)
            ax.grid(True, which="both", alpha=0.3)
            if c == 0:
                ax.set_ylabel("step time (ms)")
            if row == 0:
                ax.set_title(s)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(a.out, dpi=DPI)
    print(f"plot_states.py: wrote {a.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
