#!/usr/bin/env python3
"""Figures of one analysed run, in the style of Vinningland et al. (2007).

Usage: plot_run.py ADIR [--colour-by-label auto|yes|no]

ADIR is the output of `gasgrain analyze` (docs/ANALYSIS.md). Writes into ADIR:
  snapshots.png          grain snapshots at the strip times (Fig. 5; Fig. 7 when coloured by label)
  closeups.png           the early finger formation near the interface (Fig. 6)
  profiles.png           width-averaged P - P0 and solid fraction against height (Figs. 8, 9)
  series_early.png       bottom pressure and mean vertical grain velocity, first 20 ms (Fig. 10)
  k_moments.png          <k> and sigma_k against time (Fig. 11)
  interfaces.png         interfaces h(x) at successive times (Fig. 12)
  interface_spectra.png  interface spectra A_I(k), maxima circled (Fig. 13)
  lnA_interface.png      ln A_I of the 20 lowest modes against time (Fig. 14)
  lnA_bulk.png           ln A_S of the 20 lowest modes against time (Fig. 15)
  dispersion.png         box-averaged growth rates against k (Fig. 16)
  n_of_r.png             impacts to dissipate a fraction F of momentum (Fig. 21)
"""
import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import gg_plotlib as gp  # noqa: E402

np, plt = gp.np, gp.plt


def want_colour(mode, label):
    if mode == "yes":
        return True
    if mode == "no":
        return False
    return bool(len(label)) and int(label.max()) >= 0


def time_labels(times):
    """'t = 0.09 s' labels with as many decimals as needed to tell the times apart (at most 4)."""
    for dec in (2, 3, 4):
        labels = ["t = %.*f s" % (dec, t) for t in times]
        if len(set(labels)) == len(labels):
            break
    return labels


def plot_strip(adir, index, summary, colour_mode):
    sel = [i for i in range(len(index["set"])) if index["set"][i] == "strip"]
    if not sel:
        return None
    W, H = index["width"][sel[0]], index["height"][sel[0]]
    n = len(sel)
    panel_w = 1.25  # inches per panel
    fig_w = panel_w * n + 0.2
    fig_h = panel_w * H / W + 0.45
    fig = plt.figure(figsize=(fig_w, fig_h))
    px = W / (panel_w * gp.DPI)  # one image pixel per figure pixel
    labels = time_labels([index["t"][i] for i in sel])
    for c, i in enumerate(sel):
        x, y, r, lab = gp.load_grains(adir, index["file"][i])
        img = gp.render_grains(x, y, r, lab, 0, W, 0, H, px, want_colour(colour_mode, lab))
        left = 0.1 + c * panel_w
        ax = fig.add_axes([left / fig_w, 0.35 / fig_h, (panel_w - 0.06) / fig_w, (fig_h - 0.4) / fig_h])
        ax.imshow(img, extent=(0, W, 0, H), interpolation="nearest")
        ax.set_xticks([])
        ax.set_yticks([])
        fig.text((left + panel_w / 2 - 0.03) / fig_w, 0.12 / fig_h, labels[c],
                 ha="center", fontsize=8)
    return gp.save(fig, os.path.join(adir, "snapshots.png"))


def plot_closeups(adir, index, colour_mode):
    sel = [i for i in range(len(index["set"])) if index["set"][i] == "closeup"]
    if not sel:
        return None
    W = index["width"][sel[0]]
    # The band around the interface: from the interface tables, 4 mm below the lowest to 6 mm above.
    itf = gp.read_csv(os.path.join(adir, "interface.csv"))
    hs = [itf["h"][np.isclose(itf["t"], index["t"][i])] for i in sel]
    lo = max(0.0, min(float(np.nanmin(h)) for h in hs) - 4.0)
    hi = min(index["height"][sel[0]], max(float(np.nanmax(h)) for h in hs) + 6.0)
    fig_w = min(7.0, 9.0 / (len(sel) * (hi - lo) / W))  # at most ~9 in tall
    strip_h = fig_w * (hi - lo) / W
    fig = plt.figure(figsize=(fig_w + 0.9, strip_h * len(sel) + 0.1 * (len(sel) + 1)))
    px = W / (fig_w * gp.DPI)
    total_h = strip_h * len(sel) + 0.1 * (len(sel) + 1)
    labels = time_labels([index["t"][i] for i in sel])
    for c, i in enumerate(sel):
        x, y, r, lab = gp.load_grains(adir, index["file"][i])
        img = gp.render_grains(x, y, r, lab, 0, W, lo, hi, px, want_colour(colour_mode, lab))
        bottom = total_h - (c + 1) * (strip_h + 0.1)
        ax = fig.add_axes([0.85 / (fig_w + 0.9), bottom / total_h, fig_w / (fig_w + 0.9), strip_h / total_h])
        ax.imshow(img, extent=(0, W, lo, hi), interpolation="nearest")
        ax.set_xticks([])
        ax.set_yticks([])
        fig.text(0.05 / (fig_w + 0.9), (bottom + strip_h / 2) / total_h, labels[c],
                 fontsize=8, va="center")
    return gp.save(fig, os.path.join(adir, "closeups.png"))


def plot_profiles(adir):
    p = gp.read_csv(os.path.join(adir, "profiles.csv"))
    if not len(p["t"]):
        return None
    sets = list(dict.fromkeys(p["set"].tolist()))
    has_p = np.isfinite(p["p"]).any()
    panels = []
    if has_p:
        for s in sets:
            panels.append(("p", s))
    panels.append(("rho", "evolved" if "evolved" in sets else sets[-1]))
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 3.0), squeeze=False)
    for ax, (what, s) in zip(axes[0], panels):
        m = p["set"] == s
        for t in dict.fromkeys(p["t"][m].tolist()):
            mm = m & (p["t"] == t)
            label = ("t = %.2f ms" % (t * 1e3)) if s == "initial" else ("t = %.2f s" % t)
            ax.plot(p["y"][mm], p["p"][mm] if what == "p" else p["rho"][mm], label=label, lw=1)
        ax.set_xlabel("height (mm)")
        ax.set_ylabel("P(y) - P$_0$ (kPa)" if what == "p" else r"$\rho(y)$")
        ax.set_title({"initial": "initial pressure", "evolved": "evolved", "user": "profiles"}.get(s, s)
                     if what == "p" else "solid fraction (3-D)", fontsize=9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return gp.save(fig, os.path.join(adir, "profiles.png"))


def plot_series_early(adir):
    s = gp.read_csv(os.path.join(adir, "series_early.csv"))
    if not len(s["t"]):
        return None
    fig, axes = plt.subplots(1, 2, figsize=(7.5, 3.0))
    axes[0].plot(s["t"], s["p_bottom"], "k-", lw=1)
    axes[0].set_xlabel("time (s)")
    axes[0].set_ylabel("P(y = 0) - P$_{atm}$ (kPa)")
    axes[0].set_title("(a) pressure", fontsize=9)
    axes[1].plot(s["t"], s["mean_vy"], "k-", lw=1)
    axes[1].set_xlabel("time (s)")
    axes[1].set_ylabel(r"$\langle v_y \rangle$ (mm/s)")
    axes[1].set_title("(b) vertical velocity", fontsize=9)
    fig.tight_layout()
    return gp.save(fig, os.path.join(adir, "series_early.png"))


def plot_k_moments(adir, summary):
    m = gp.read_csv(os.path.join(adir, "spectrum_moments.csv"))
    fig, axes = plt.subplots(1, 2, figsize=(7.5, 3.0))
    tb = (summary.get("breakthrough") or {}).get("t_s")
    pl = summary.get("mean_k_plateau") or {}
    for ax, col, lab in ((axes[0], "mean_k", r"$\langle k \rangle$ (1/cm)"), (axes[1], "sigma_k", r"$\sigma_k$ (1/cm)")):
        ax.plot(m["t"], m[col], "k.-", lw=1, ms=3, label="simulation")
        if tb is not None:
            ax.axvline(tb, color="r", ls="--", lw=0.8, label="breakthrough")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(lab)
        ax.set_ylim(bottom=0)
    if pl.get("value_cm") is not None:
        axes[0].hlines(pl["value_cm"], pl["t0_s"], pl["t1_s"], colors="b", lw=1.5,
                       label=r"plateau %.2f cm$^{-1}$" % pl["value_cm"])
    axes[0].legend(fontsize=7)
    axes[0].set_title("(a) mean wave number", fontsize=9)
    axes[1].set_title("(b) standard deviation", fontsize=9)
    fig.tight_layout()
    return gp.save(fig, os.path.join(adir, "k_moments.png"))


def interface_times(times, step=0.024, t0=0.002, t1=0.29):
    """The paper's Fig. 12 times (every 24 ms from 2 ms to 0.29 s), else 12 spread over the run."""
    tol = max(0.5 * float(np.median(np.diff(times))) if len(times) > 1 else 0.0, 1e-9)
    idx = gp.nearest_times(times, np.arange(t0, min(t1, times[-1]) + 1e-9, step), tol)
    if len(idx) < 4:
        idx = gp.nearest_times(times, np.linspace(times[0], times[-1], min(12, len(times))), np.inf)
    return idx


def plot_interfaces(adir):
    itf = gp.read_csv(os.path.join(adir, "interface.csv"))
    times = np.array(sorted(set(itf["t"].tolist())))
    idx = interface_times(times)
    cmap = plt.get_cmap("viridis")
    fig, ax = plt.subplots(figsize=(4.5, 3.6))
    for c, i in enumerate(idx):
        m = itf["t"] == times[i]
        ax.plot(itf["x"][m], itf["h"][m], color=cmap(c / max(1, len(idx) - 1)), lw=0.9)
    ax.set_xlabel("width (mm)")
    ax.set_ylabel("height (mm)")
    ax.set_title("interfaces, t = %.3f ... %.3f s" % (times[idx[0]], times[idx[-1]]), fontsize=9)
    fig.tight_layout()
    out = [gp.save(fig, os.path.join(adir, "interfaces.png"))]

    sp = gp.read_csv(os.path.join(adir, "interface_spectra.csv"))
    fig, ax = plt.subplots(figsize=(4.5, 3.6))
    every_second = idx[1::2] if len(idx) > 3 else idx
    kmax_plot = max(4.5, 4 * float(np.min(sp["k"])))
    for c, i in enumerate(every_second):
        m = (sp["t"] == times[i]) & (sp["k"] <= kmax_plot)
        col = cmap(c / max(1, len(every_second) - 1))
        ax.plot(sp["k"][m], sp["A_I"][m], color=col, lw=1, label="t = %.2f s" % times[i])
        j = int(np.argmax(sp["A_I"][m]))
        ax.plot(sp["k"][m][j], sp["A_I"][m][j], "o", mfc="none", color=col)
    ax.set_xlabel("wave number (1/cm)")
    ax.set_ylabel("amplitude (mm)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    out.append(gp.save(fig, os.path.join(adir, "interface_spectra.png")))
    return out


def plot_lnA(adir, summary):
    md = gp.read_csv(os.path.join(adir, "modes.csv"))
    win = (summary.get("growth") or {}).get("window_s") or [None, None]
    out = []
    for col, name, ylab in (("lnA_I", "lnA_interface.png", r"ln $A_I$"), ("lnA_S", "lnA_bulk.png", r"ln $A_S$")):
        ns = sorted(set(md["n"].astype(int).tolist()))
        groups = [ns[i:i + 5] for i in range(0, len(ns), 5)][:4]
        fig, axes = plt.subplots(2, 2, figsize=(8, 5.6), squeeze=False)
        for ax, grp in zip(axes.flat, groups):
            for n in grp:
                m = md["n"] == n
                ax.plot(md["t"][m], md[col][m], lw=1, label=r"k = %.2f cm$^{-1}$" % md["k"][m][0])
            for w in win:
                if w is not None:
                    ax.axvline(w, color="k", lw=0.6, ls=":")
            ax.set_xlabel("time (s)")
            ax.set_ylabel(ylab)
            ax.legend(fontsize=6)
        for ax in list(axes.flat)[len(groups):]:
            ax.axis("off")
        fig.tight_layout()
        out.append(gp.save(fig, os.path.join(adir, name)))
    return out


def plot_dispersion(adir, summary):
    g = gp.read_csv(os.path.join(adir, "growth_rates.csv"))
    win = (summary.get("growth") or {}).get("window_s")
    fig, axes = plt.subplots(1, 2, figsize=(7.5, 3.0))
    for ax, key, title, lab in ((axes[0], "interface", "(a) interface", r"growth rate, $\alpha_I$ (1/s)"),
                                (axes[1], "bulk", "(b) solid fraction", r"growth rate, $\alpha_S$ (1/s)")):
        ok = np.isfinite(g["rate_" + key])
        ax.errorbar(g["k_centre"][ok], g["rate_" + key][ok], yerr=np.nan_to_num(g["std_" + key][ok]),
                    fmt="ko-", ms=3, lw=1, capsize=2)
        ax.set_xlabel("wave number, k (1/cm)")
        ax.set_ylabel(lab)
        ax.set_title(title + (" (window %.3g-%.3g s)" % tuple(win) if win else ""), fontsize=9)
    fig.tight_layout()
    return gp.save(fig, os.path.join(adir, "dispersion.png"))


def plot_n_of_r(adir):
    d = gp.read_csv(os.path.join(adir, "n_of_r.csv"))
    fig, ax = plt.subplots(figsize=(4.5, 3.4))
    for col, lab, ls in (("n_F999", "F = 99.9 %", "-"), ("n_F99", "F = 99.0 %", "--"), ("n_F90", "F = 90.0 %", ":")):
        ax.semilogy(d["r"], d[col], "k", ls=ls, lw=1, label=lab)
    ax.set_xlabel("restitution coefficient, r")
    ax.set_ylabel("number of impacts, n")
    ax.set_xlim(0, 1)
    ax.set_ylim(1, 1000)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return gp.save(fig, os.path.join(adir, "n_of_r.png"))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("adir", help="analysis folder written by gasgrain analyze (or the run folder)")
    ap.add_argument("--colour-by-label", choices=("auto", "yes", "no"), default="auto",
                    help="colour grains by label (banded runs); auto: when any grain has a label >= 0")
    args = ap.parse_args(argv)
    adir = gp.analysis_dir(args.adir)
    summary = gp.read_summary(adir)
    written = []
    index = gp.grains_index(adir)
    if index is not None:
        written.append(plot_strip(adir, index, summary, args.colour_by_label))
        written.append(plot_closeups(adir, index, args.colour_by_label))
    written.append(plot_profiles(adir))
    written.append(plot_series_early(adir))
    written.append(plot_k_moments(adir, summary))
    written += plot_interfaces(adir)
    written += plot_lnA(adir, summary)
    written.append(plot_dispersion(adir, summary))
    written.append(plot_n_of_r(adir))
    for w in written:
        if w:
            print("plot: %s (%d kB)" % (w, (os.path.getsize(w) + 512) // 1024))
    return 0


if __name__ == "__main__":
    sys.exit(main())
