#!/usr/bin/env python3
"""The spread of an ensemble of equivalent runs (gasgrain study ensemble).

Usage: ensemble.py RUN [RUN ...] --out DIR [--times 0.1,0.2,0.3] [--early-end 0.02]

Each RUN is a run folder that `gasgrain analyze` has analysed (series.csv, analysis/). Writes into DIR:
  ensemble.json       per observable the mean, the sample standard deviation (n - 1) and the count
                      across the members: time series of <k>, sigma_k (analysis/spectrum_moments.csv,
                      at the snapshots), p_bottom and mean_vy (series.csv); scalars from each
                      analysis/summary.json (breakthrough time, growth-rate maxima, <k> plateau, early
                      extremes) with each member's value, and <k> at --times; units in the keys
  ensemble_k.png      <k>(t) and sigma_k(t): the members thin, the mean with a +-1 std band
  ensemble_early.png  p_bottom(t) and mean_vy(t) over the first --early-end seconds, the same way
and prints a short table of the scalars.
"""
import argparse
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gg_plotlib as gp  # noqa: E402

np, plt = gp.np, gp.plt

# Times of two members are the same row when they agree to this (s): both come from the same step
# count times the same h.
TIME_MATCH_S = 1e-9


def load_member(run):
    adir = gp.analysis_dir(run)
    # series.csv is the run's, beside its analysis folder.
    run_dir = os.path.dirname(os.path.normpath(adir)) if adir == run else run
    series_path = os.path.join(run_dir, "series.csv")
    series = gp.read_csv(series_path) if os.path.exists(series_path) else None
    return {
        "run": run,
        "name": os.path.basename(os.path.normpath(run)),
        "summary": gp.read_summary(adir),
        "moments": gp.read_csv(os.path.join(adir, "spectrum_moments.csv")),
        "series": series,
    }


def get(d, path):
    """summary.json value at 'a.b.c' as a float, NaN when missing or null."""
    for k in path.split("."):
        if not isinstance(d, dict) or d.get(k) is None:
            return math.nan
        d = d[k]
    try:
        return float(d)
    except (TypeError, ValueError):
        return math.nan


def stats(values):
    """mean, sample std (n - 1) and count of the finite values; None where undefined (JSON null)."""
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    mean = float(v.mean()) if len(v) else None
    std = float(v.std(ddof=1)) if len(v) >= 2 else None
    return mean, std, int(len(v))


def jnum(x):
    return None if x is None or not np.isfinite(x) else float(x)


def common_series(members, table, col, scale):
    """Rows at times every member has: (t, values[member, row] * scale)."""
    keys = None
    per = []
    for m in members:
        tab = m[table]
        if tab is None or col not in tab:
            return None, None
        k = np.round(tab["t"] / TIME_MATCH_S).astype(np.int64)
        per.append(dict(zip(k.tolist(), (tab[col] * scale).tolist())))
        keys = set(per[-1]) if keys is None else keys & set(per[-1])
    keys = sorted(keys)
    t = np.array(keys, dtype=float) * TIME_MATCH_S
    vals = np.array([[p[k] for k in keys] for p in per], dtype=float)
    return t, vals


def band(vals):
    """Per column: mean and sample std (n - 1) over the members with a finite value, and their count."""
    ok = np.isfinite(vals)
    n = ok.sum(axis=0)
    safe = np.where(ok, vals, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n > 0, safe.sum(axis=0) / np.maximum(n, 1), np.nan)
        dev = np.where(ok, vals - mean, 0.0)
        std = np.where(n >= 2, np.sqrt((dev ** 2).sum(axis=0) / np.maximum(n - 1, 1)), np.nan)
    return mean, std, n


def series_json(t, vals, unit_note):
    mean, std, n = band(vals)
    return {"unit": unit_note, "t_s": [float(x) for x in t], "mean": [jnum(x) for x in mean],
            "std": [jnum(x) for x in std], "n": [int(x) for x in n]}


def value_near(m, t_want):
    """<k> (1/cm) at the snapshot nearest t_want, within half the median snapshot spacing; else NaN."""
    t, k = m["moments"]["t"], m["moments"]["mean_k"]
    if not len(t):
        return math.nan
    i = int(np.argmin(np.abs(t - t_want)))
    spacing = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    return float(k[i]) if abs(t[i] - t_want) <= max(0.5 * spacing, 1e-9) else math.nan


SCALARS = [
    ("breakthrough_s", "breakthrough.t_s", "breakthrough time (s), resolution the snapshot interval"),
    ("mean_k_plateau_cm", "mean_k_plateau.value_cm", "<k> plateau (1/cm)"),
    ("growth_bulk_max_per_s", "growth.bulk.max_rate_per_s", "largest box-averaged bulk growth rate (1/s)"),
    ("growth_bulk_k_cm", "growth.bulk.k_cm", "its box centre (1/cm)"),
    ("growth_interface_max_per_s", "growth.interface.max_rate_per_s", "largest box-averaged interface growth rate (1/s)"),
    ("growth_interface_k_cm", "growth.interface.k_cm", "its box centre (1/cm)"),
    ("p_bottom_max_kPa", "early.p_bottom_max_kPa", "largest early bottom pressure P - P0 (kPa)"),
    ("mean_vy_min_mm_s", "early.mean_vy_min_mm_s", "most negative early mean vertical velocity (mm/s)"),
]


def scalar_json(values, what):
    mean, std, n = stats(values)
    return {"what": what, "mean": mean, "std": std, "n": n, "values": [jnum(v) for v in values]}


def plot_band(ax, t, vals, colour, label):
    for row in vals:
        ax.plot(t, row, lw=0.5, color=colour, alpha=0.45)
    mean, std, _ = band(vals)
    ax.fill_between(t, mean - std, mean + std, color=colour, alpha=0.25, lw=0, label=r"mean $\pm$ 1 std")
    ax.plot(t, mean, lw=1.6, color=colour, label=label)


def plot_k(out, tk, kvals, svals, bt, n):
    fig, axes = plt.subplots(1, 2, figsize=(7.5, 3.0))
    for ax, vals, name in ((axes[0], kvals, r"$\langle k \rangle$"), (axes[1], svals, r"$\sigma_k$")):
        plot_band(ax, tk, vals, "C0", "mean of %d" % n)
        if bt[0] is not None:
            lo, hi = (bt[0] - bt[1], bt[0] + bt[1]) if bt[1] is not None else (bt[0], bt[0])
            ax.axvspan(lo, hi, color="C3", alpha=0.15, lw=0)
            ax.axvline(bt[0], color="C3", lw=0.8, ls="--", label="breakthrough")
        ax.set_xlabel("time (s)")
        ax.set_ylim(bottom=0)
        ax.set_ylabel(name + " (1/cm)")
    axes[0].set_title("(a) mean wave number", fontsize=9)
    axes[1].set_title("(b) spectral width", fontsize=9)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return gp.save(fig, out)


def plot_early(out, t, pvals, vvals, early_end, n):
    keep = t <= early_end + 1e-12
    fig, axes = plt.subplots(1, 2, figsize=(7.5, 3.0))
    plot_band(axes[0], t[keep], pvals[:, keep], "C0", "mean of %d" % n)
    plot_band(axes[1], t[keep], vvals[:, keep], "C1", "mean of %d" % n)
    # The band may be thinner than the line: say how wide it is.
    for ax, vals, unit in ((axes[0], pvals, "kPa"), (axes[1], vvals, "mm/s")):
        std = band(vals[:, keep])[1]
        if np.isfinite(std).any():
            ax.text(0.97, 0.5, "largest std %.2g %s" % (np.nanmax(std), unit), transform=ax.transAxes, ha="right",
                    fontsize=7)
    axes[0].set_ylabel("P(y = 0) - P$_{atm}$ (kPa)")
    axes[1].set_ylabel(r"$\langle v_y \rangle$ (mm/s)")
    axes[0].set_title("(a) bottom pressure", fontsize=9)
    axes[1].set_title("(b) mean vertical grain velocity", fontsize=9)
    for ax in axes:
        ax.set_xlabel("time (s)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return gp.save(fig, out)


def fmt(x, digits=3):
    return "-" if x is None else "%.*g" % (digits, x)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", help="analysed run folders, one per member")
    ap.add_argument("--out", required=True, help="folder for ensemble.json and the figures")
    ap.add_argument("--times", default="0.1,0.2,0.3", help="times (s) at which <k> is tabulated")
    ap.add_argument("--early-end", type=float, default=0.02, help="end of the early figure (s)")
    args = ap.parse_args(argv)
    members = [load_member(r) for r in args.runs]
    n = len(members)
    os.makedirs(args.out, exist_ok=True)

    out = {
        "kind": "gasgrain-ensemble",
        "members": [m["name"] for m in members],
        "runs": [os.path.relpath(m["run"], args.out) for m in members],  # relative: the folder can move
        "n_members": n,
        "std": "sample standard deviation across the members (n - 1); null with fewer than 2 finite values",
        "series": {},
    }
    tk, kvals = common_series(members, "moments", "mean_k", 1.0)
    _, svals = common_series(members, "moments", "sigma_k", 1.0)
    out["series"]["mean_k_cm"] = series_json(tk, kvals, "1/cm, at the snapshots")
    out["series"]["sigma_k_cm"] = series_json(tk, svals, "1/cm, at the snapshots")
    ts, pvals = common_series(members, "series", "p_bottom", 1e-3)  # Pa -> kPa
    _, vvals = common_series(members, "series", "mean_vy", 1e3)     # m/s -> mm/s
    if ts is not None:
        out["series"]["p_bottom_kPa"] = series_json(ts, pvals, "kPa (P - P0, bottom grid row), series.csv rows")
        out["series"]["mean_vy_mm_s"] = series_json(ts, vvals, "mm/s, series.csv rows")

    scalars = {}
    for key, path, what in SCALARS:
        scalars[key] = scalar_json([get(m["summary"], path) for m in members], what)
    for t in [float(x) for x in args.times.split(",") if x.strip()]:
        scalars["mean_k_cm_at_%g_s" % t] = scalar_json([value_near(m, t) for m in members],
                                                        "<k> (1/cm) at the snapshot nearest %g s" % t)
    out.update(scalars)  # "breakthrough_s": {"mean", "std", "n", "values"}, ...

    path = os.path.join(args.out, "ensemble.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    written = [path]
    bt = (scalars["breakthrough_s"]["mean"], scalars["breakthrough_s"]["std"])
    written.append(plot_k(os.path.join(args.out, "ensemble_k.png"), tk, kvals, svals, bt, n))
    if ts is not None:
        written.append(plot_early(os.path.join(args.out, "ensemble_early.png"), ts, pvals, vvals, args.early_end, n))

    print("ensemble of %d members (%s): mean +- sample std (n - 1), [min, max]" % (n, ", ".join(out["members"])))
    print("| observable | mean | std | min | max | n |")
    print("|---|---|---|---|---|---|")
    for key, val in scalars.items():
        v = [x for x in val["values"] if x is not None]
        print("| %s | %s | %s | %s | %s | %d |" % (key, fmt(val["mean"], 4), fmt(val["std"], 2),
                                                  fmt(min(v) if v else None, 4), fmt(max(v) if v else None, 4), val["n"]))
    for w in written:
        print("ensemble: %s (%d kB)" % (w, (os.path.getsize(w) + 512) // 1024))
    return 0


if __name__ == "__main__":
    sys.exit(main())
