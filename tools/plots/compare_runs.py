#!/usr/bin/env python3
"""Overlays of several analysed runs (the density, interface and restitution studies).

Usage: compare_runs.py DIR [DIR ...] --out OUTDIR [--labels A,B,...] [--prefix NAME]
                       [--strip-times 0.125,0.25] [--full]

Each DIR is an analysis folder written by `gasgrain analyze` (or a run folder holding analysis/).
Writes into OUTDIR:
  PREFIX_k.png           <k> and sigma_k against time, one curve per run, each ending at its breakthrough
                         (marked) like the paper's Figs. 17 and 18; --full draws the whole run
  PREFIX_series.png      bottom pressure and mean vertical velocity, first 20 ms (Fig. 10 overlaid)
  PREFIX_dispersion.png  box-averaged growth rates, interface and bulk (Fig. 16 overlaid)
  PREFIX_strips.png      with --strip-times: one row per time, one column per run (Fig. 20)
and PREFIX_summary.csv with the summary numbers of each run side by side.
"""
import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gg_plotlib as gp  # noqa: E402

np, plt = gp.np, gp.plt


def load_run(path, label):
    adir = gp.analysis_dir(path)
    return {
        "adir": adir,
        "label": label,
        "summary": gp.read_summary(adir),
        "moments": gp.read_csv(os.path.join(adir, "spectrum_moments.csv")),
        "early": gp.read_csv(os.path.join(adir, "series_early.csv")),
        "growth": gp.read_csv(os.path.join(adir, "growth_rates.csv")),
        "index": gp.grains_index(adir),
    }


def breakthrough(run):
    return (run["summary"].get("breakthrough") or {}).get("t_s")


def plot_k(runs, out, full):
    fig, axes = plt.subplots(1, 2, figsize=(7.5, 3.0))
    for run in runs:
        m = run["moments"]
        tb = breakthrough(run)
        keep = np.ones(len(m["t"]), bool) if (full or tb is None) else (m["t"] <= tb + 1e-12)
        for ax, col in ((axes[0], "mean_k"), (axes[1], "sigma_k")):
            line, = ax.plot(m["t"][keep], m[col][keep], lw=1, label=run["label"])
            if tb is not None and keep.any():
                last = np.nonzero(keep)[0][-1]
                ax.plot(m["t"][last], m[col][last], "o", color=line.get_color(), ms=4)
    axes[0].set_ylabel(r"$\langle k \rangle$ (1/cm)")
    axes[1].set_ylabel(r"$\sigma_k$ (1/cm)")
    axes[0].set_title("(a) mean wave number", fontsize=9)
    axes[1].set_title("(b) standard deviation", fontsize=9)
    for ax in axes:
        ax.set_xlabel("time (s)")
        ax.set_ylim(bottom=0)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return gp.save(fig, out)


def plot_series(runs, out):
    fig, axes = plt.subplots(1, 2, figsize=(7.5, 3.0))
    for run in runs:
        e = run["early"]
        if not len(e["t"]):
            continue
        axes[0].plot(e["t"], e["p_bottom"], lw=1, label=run["label"])
        axes[1].plot(e["t"], e["mean_vy"], lw=1, label=run["label"])
    axes[0].set_ylabel("P(y = 0) - P$_{atm}$ (kPa)")
    axes[1].set_ylabel(r"$\langle v_y \rangle$ (mm/s)")
    for ax in axes:
        ax.set_xlabel("time (s)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return gp.save(fig, out)


def plot_dispersion(runs, out):
    fig, axes = plt.subplots(1, 2, figsize=(7.5, 3.0))
    for run in runs:
        g = run["growth"]
        for ax, key in ((axes[0], "interface"), (axes[1], "bulk")):
            ok = np.isfinite(g["rate_" + key])
            ax.errorbar(g["k_centre"][ok], g["rate_" + key][ok], yerr=np.nan_to_num(g["std_" + key][ok]),
                        fmt="o-", ms=3, lw=1, capsize=2, label=run["label"])
    axes[0].set_title("(a) interface", fontsize=9)
    axes[1].set_title("(b) solid fraction", fontsize=9)
    for ax in axes:
        ax.set_xlabel("wave number, k (1/cm)")
        ax.set_ylabel("growth rate (1/s)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return gp.save(fig, out)


def plot_strips(runs, times, out):
    cols = [r for r in runs if r["index"] is not None]
    if not cols:
        return None
    W = cols[0]["index"]["width"][0]
    H = cols[0]["index"]["height"][0]
    panel_w = 1.1
    fig_w, fig_h = panel_w * len(cols) + 0.7, (panel_w * H / W + 0.1) * len(times) + 0.35
    fig = plt.figure(figsize=(fig_w, fig_h))
    px = W / (panel_w * gp.DPI)
    row_h = panel_w * H / W + 0.1
    for r_i, t in enumerate(times):
        bottom = fig_h - (r_i + 1) * row_h
        fig.text(0.05 / fig_w, (bottom + row_h / 2) / fig_h, "t = %.3f s" % t, fontsize=7, rotation=90, va="center")
        for c_i, run in enumerate(cols):
            idx = run["index"]
            i = int(np.argmin(np.abs(idx["t"] - t)))
            ax = fig.add_axes([(0.6 + c_i * panel_w) / fig_w, bottom / fig_h, (panel_w - 0.05) / fig_w,
                               (row_h - 0.1) / fig_h])
            if abs(idx["t"][i] - t) > 0.01:
                ax.text(0.5, 0.5, "no snapshot\nnear %.3f s" % t, ha="center", va="center", fontsize=6,
                        transform=ax.transAxes)
            else:
                x, y, r, lab = gp.load_grains(run["adir"], idx["file"][i])
                ax.imshow(gp.render_grains(x, y, r, lab, 0, W, 0, H, px), extent=(0, W, 0, H),
                          interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if r_i == len(times) - 1:
                ax.set_xlabel(run["label"], fontsize=7)
    return gp.save(fig, out)


def write_summary(runs, out):
    keys = [("breakthrough_s", lambda s: (s.get("breakthrough") or {}).get("t_s")),
            ("mean_k_plateau_cm", lambda s: (s.get("mean_k_plateau") or {}).get("value_cm")),
            ("mean_k_plateau_std_cm", lambda s: (s.get("mean_k_plateau") or {}).get("std_cm")),
            ("growth_max_bulk_per_s", lambda s: ((s.get("growth") or {}).get("bulk") or {}).get("max_rate_per_s")),
            ("growth_max_bulk_k_cm", lambda s: ((s.get("growth") or {}).get("bulk") or {}).get("k_cm")),
            ("growth_max_interface_per_s",
             lambda s: ((s.get("growth") or {}).get("interface") or {}).get("max_rate_per_s")),
            ("growth_max_interface_k_cm", lambda s: ((s.get("growth") or {}).get("interface") or {}).get("k_cm")),
            ("p_bottom_max_kPa", lambda s: (s.get("early") or {}).get("p_bottom_max_kPa")),
            ("mean_vy_end_mm_s", lambda s: (s.get("early") or {}).get("mean_vy_end_mm_s"))]
    with open(out, "w") as f:
        f.write("# summary numbers of each run (from its summary.json); units in the column names\n")
        f.write("run,label," + ",".join(k for k, _ in keys) + "\n")
        for run in runs:
            vals = [g(run["summary"]) for _, g in keys]
            f.write("%s,%s,%s\n" % (run["adir"], run["label"],
                                    ",".join("nan" if v is None else repr(v) for v in vals)))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dirs", nargs="+")
    ap.add_argument("--out", required=True, help="folder for the figures")
    ap.add_argument("--labels", help="comma-separated legend labels, one per DIR (default: folder names)")
    ap.add_argument("--prefix", default="compare")
    ap.add_argument("--strip-times", help="comma-separated times (s) for the side-by-side snapshots")
    ap.add_argument("--full", action="store_true", help="draw <k>, sigma_k past breakthrough")
    args = ap.parse_args(argv)
    labels = args.labels.split(",") if args.labels else [os.path.basename(os.path.normpath(d)) for d in args.dirs]
    if len(labels) != len(args.dirs):
        raise SystemExit("compare_runs: %d labels for %d folders" % (len(labels), len(args.dirs)))
    runs = [load_run(d, lab) for d, lab in zip(args.dirs, labels)]
    os.makedirs(args.out, exist_ok=True)
    p = os.path.join(args.out, args.prefix)
    written = [plot_k(runs, p + "_k.png", args.full), plot_series(runs, p + "_series.png"),
               plot_dispersion(runs, p + "_dispersion.png"), write_summary(runs, p + "_summary.csv")]
    if args.strip_times:
        written.append(plot_strips(runs, [float(t) for t in args.strip_times.split(",")], p + "_strips.png"))
    for w in written:
        if w:
            print("compare: %s (%d kB)" % (w, (os.path.getsize(w) + 512) // 1024))
    return 0


if __name__ == "__main__":
    sys.exit(main())
