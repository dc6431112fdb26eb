#!/usr/bin/env python3
"""Figures of the solver and accuracy studies (`gasgrain study solvers|accuracy`).

Usage: plot_study.py STUDY_DIR [--out OUTDIR]

Reads STUDY_DIR/study.json (the plan), STUDY_DIR/table.csv (the table) and each run's series.csv, and
writes into OUTDIR (default STUDY_DIR):
  solvers study:
    solvers_cost.png     (a) time per step of each row, split into contact solve, pressure solve and the
                         rest, with sweeps and pressure iterations per step; (b) the largest relative
                         difference along the series of p_bottom, mean_vy and max_overlap from the reference
    solvers_series.png   p_bottom(t), mean_vy(t) of every run, and |p_bottom - reference| against t
  accuracy study:
    accuracy_<knob>.png  one cost-error plot per knob (contact tolerance, time step, grid, pressure
                         tolerance): wall time of the run against the relative error in p_bottom(t),
                         mean_vy(t), <k>(t) and max overlap, each point labelled with its setting
docs/STUDIES.md describes the studies and every column.
"""
import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gg_plotlib as gp  # noqa: E402

np, plt = gp.np, gp.plt


def rows_of(table):
    n = len(table["dir"])
    return [{k: v[i] for k, v in table.items()} for i in range(n)]


def finite_pos(x):
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if np.isfinite(x) and x > 0 else None


def fnum(x):
    try:
        x = float(x)
    except (TypeError, ValueError):
        return float("nan")
    return x


def read_series(study_dir, run):
    path = os.path.join(study_dir, run, "series.csv")
    return gp.read_csv(path) if os.path.exists(path) else None


def plot_solvers_cost(rows, out):
    n = len(rows)
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 0.32 * n + 1.3), sharey=True)
    y = np.arange(n)[::-1]
    names = ["%s: %s" % (r["group"], r["label"]) for r in rows]
    solve = np.array([fnum(r["contact_solve_ms"]) for r in rows])
    press = np.array([fnum(r["pressure_ms"]) for r in rows])
    step = np.array([fnum(r["step_ms"]) for r in rows])
    rest = np.clip(np.nan_to_num(step) - np.nan_to_num(solve) - np.nan_to_num(press), 0, None)
    ax = axes[0]
    ax.barh(y, np.nan_to_num(solve), color="tab:blue", label="contact solve")
    ax.barh(y, np.nan_to_num(press), left=np.nan_to_num(solve), color="tab:orange", label="pressure solve")
    ax.barh(y, rest, left=np.nan_to_num(solve) + np.nan_to_num(press), color="0.7", label="rest of the step")
    for yi, r, s in zip(y, rows, step):
        if np.isfinite(s):
            ax.text(s, yi, "  %.0f sw, %.0f it" % (fnum(r["sweeps_mean"]), fnum(r["pressure_iters_mean"])),
                    va="center", fontsize=6)
    ax.set_yticks(y)
    ax.set_yticklabels(names, fontsize=7)
    ax.set_xlabel("time per step (ms)")
    ax.set_title("(a) cost; sweeps (sw) and pressure iterations (it) per step", fontsize=8)
    ax.legend(fontsize=6, loc="lower right")
    ax.set_xlim(0, np.nanmax(np.append(step, 1.0)) * 1.45)
    ax = axes[1]
    for col, mk, lab in (("d_p_bottom_max", "o", "p_bottom"), ("d_mean_vy_max", "s", "mean_vy"),
                         ("d_max_overlap_max", "^", "max_overlap")):
        xs = [finite_pos(r[col]) for r in rows]
        ax.plot([x for x in xs if x], [yi for yi, x in zip(y, xs) if x], mk, ms=4, ls="none", label=lab)
    ax.set_xscale("log")
    ax.set_xlabel("largest difference from the reference\n(relative; max_overlap in units of d)")
    ax.set_title("(b) difference along the series", fontsize=8)
    ax.legend(fontsize=6)
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    fig.tight_layout()
    return gp.save(fig, out)


def plot_solvers_series(study_dir, rows, ref, out):
    runs = []
    for r in rows:
        if r["dir"] not in [d for d, _ in runs]:
            runs.append((r["dir"], r["label"]))
    fig, axes = plt.subplots(1, 3, figsize=(10.0, 3.0))
    ref_s = read_series(study_dir, ref) if ref else None
    for d, label in runs:
        s = read_series(study_dir, d)
        if s is None or not len(s["t"]):
            continue
        is_ref = d == ref
        kw = dict(lw=2.0, color="k", zorder=1) if is_ref else dict(lw=0.8)
        if "p_bottom" in s:
            axes[0].plot(s["t"] * 1e3, s["p_bottom"] / 1e3, label=label, **kw)
        axes[1].plot(s["t"] * 1e3, s["mean_vy"] * 1e3, label=label, **kw)
        if ref_s is not None and not is_ref and "p_bottom" in s and "p_bottom" in ref_s:
            n = min(len(s["t"]), len(ref_s["t"]))
            same = np.abs(s["t"][:n] - ref_s["t"][:n]) < 1e-9
            diff = np.abs(s["p_bottom"][:n] - ref_s["p_bottom"][:n])[same]
            t = s["t"][:n][same]
            keep = diff > 0
            axes[2].plot(t[keep] * 1e3, diff[keep], lw=0.8, label=label)
    axes[0].set_ylabel("p_bottom = P(y = 0) - P0 (kPa)")
    axes[1].set_ylabel("mean v_y (mm/s)")
    axes[2].set_ylabel("|p_bottom - reference| (Pa)")
    axes[2].set_yscale("log")
    for ax in axes:
        ax.set_xlabel("time (ms)")
    axes[0].legend(fontsize=5)
    fig.tight_layout()
    return gp.save(fig, out)



def plot_accuracy(rows, group, out):
    sel = [r for r in rows if r["group"] == group]
    fig, ax = plt.subplots(figsize=(5.0, 3.6))
    drew = False
    for col, mk, lab in (("err_p_bottom", "o-", "p_bottom(t)"), ("err_mean_vy", "s-", "mean_vy(t)"),
                         ("err_mean_k", "^-", "<k>(t)"), ("err_max_overlap", "v-", "max overlap(t) / d")):
        pts = [(fnum(r["wall_s"]), finite_pos(r[col]), r["label"]) for r in sel]
        pts = [p for p in pts if np.isfinite(p[0]) and p[1]]
        pts.sort()
        if not pts:
            continue
        ax.plot([p[0] for p in pts], [p[1] for p in pts], mk, ms=4, lw=0.8, label=lab)
        if col == "err_p_bottom":
            for x, e, lab_ in pts:
                ax.annotate(lab_, (x, e), fontsize=6, xytext=(3, 3), textcoords="offset points")
        drew = True
    refs = sorted(set(r["reference"] for r in sel))
    for ref in refs:  # the reference's own cost, for scale
        cost = [fnum(r["wall_s"]) for r in rows if r["dir"] == ref]
        if cost and np.isfinite(cost[0]) and cost[0] > 0:
            ax.axvline(cost[0], color="0.5", ls="--", lw=0.8)
            ax.text(cost[0], 0.02, " %s" % ref, rotation=90, fontsize=6, color="0.4", transform=ax.get_xaxis_transform())
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall time of the run (s)")
    ax.set_ylabel("largest error along the run\n(relative to the reference; overlap in units of d)")
    ax.set_title("%s (reference: %s)" % (group, ", ".join(refs)), fontsize=8)
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    if drew:
        ax.legend(fontsize=6)
    else:
        ax.text(0.5, 0.5, "no errors yet\n(reference or members not complete)", ha="center", va="center",
                transform=ax.transAxes, fontsize=8)
    fig.tight_layout()
    return gp.save(fig, out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("study_dir")
    ap.add_argument("--out", help="folder for the figures (default: the study directory)")
    args = ap.parse_args(argv)
    with open(os.path.join(args.study_dir, "study.json")) as f:
        plan = json.load(f)
    table = gp.read_csv(os.path.join(args.study_dir, "table.csv"))
    rows = rows_of(table)
    out = args.out or args.study_dir
    os.makedirs(out, exist_ok=True)
    ref = next((m["dir"] for m in plan["members"] if m.get("reference")), None)
    written = []
    if plan["type"] == "solvers":
        written.append(plot_solvers_cost(rows, os.path.join(out, "solvers_cost.png")))
        written.append(plot_solvers_series(args.study_dir, rows, ref, os.path.join(out, "solvers_series.png")))
    elif plan["type"] == "accuracy":
        groups = []
        for r in rows:
            if r["group"] not in ("reference", "baseline") and r["group"] not in groups:
                groups.append(r["group"])
        for g in groups:
            written.append(plot_accuracy(rows, g, os.path.join(out, "accuracy_%s.png" % g.replace(" ", "_"))))
    else:
        raise SystemExit("plot_study: study type %r has no study figures (compare_runs.py draws those)" % plan["type"])
    for w in written:
        print("plot_study: %s (%d kB)" % (w, (os.path.getsize(w) + 512) // 1024))
    return 0


if __name__ == "__main__":
    sys.exit(main())
