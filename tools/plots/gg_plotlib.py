"""Shared helpers of the gasgrain plotting scripts (matplotlib + numpy only).

Reads the files that `gasgrain analyze` writes (docs/ANALYSIS.md) and renders grain snapshots as images:
black grains on white (or coloured by label), like the paper's Figs. 5, 6, 7 and 20.
"""
import csv
import os
import sys

try:
    import numpy as np
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: F401  (re-exported for the scripts)
except ImportError as exc:  # pragma: no cover - depends on the machine
    # A python without them (a pyenv one, say) hands the script to the system's, where Debian's
    # packages are ($GASGRAIN_PYTHON first), as `gasgrain analyze` looks for one.
    for _exe in (os.environ.get("GASGRAIN_PYTHON"), "/usr/bin/python3"):
        if _exe and os.path.exists(_exe) and os.path.realpath(_exe) != os.path.realpath(sys.executable):
            os.execv(_exe, [_exe] + sys.argv)
    sys.stderr.write(
        "gasgrain plots: %s\n  needs python3 with matplotlib and numpy "
        "(Debian: apt-get install python3-matplotlib python3-numpy, or tools/setup.sh)\n" % exc
    )
    sys.exit(3)

DPI = 100
MAX_PNG_BYTES = 150 * 1024

# Colours of grain labels (banded runs): -1 (no label) black; 0 and 1 the two band colours.
LABEL_COLOURS = {
    -1: (0.0, 0.0, 0.0),
    0: (0.10, 0.18, 0.45),
    1: (0.90, 0.48, 0.05),
}


def label_colour(label):
    if label in LABEL_COLOURS:
        return LABEL_COLOURS[label]
    tab = matplotlib.colormaps["tab10"]
    return tab(int(label) % 10)[:3]


def read_csv(path):
    """A CSV with '#' comment lines and a header row -> dict of column name -> numpy array.

    Numeric columns become float arrays ('nan' allowed); other columns stay arrays of strings.
    """
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(line for line in f if not line.lstrip().startswith("#"))]
    if not rows:
        raise SystemExit("gasgrain plots: %s has no header row" % path)
    header, body = rows[0], rows[1:]
    cols = {}
    for c, name in enumerate(header):
        values = [r[c] for r in body]
        try:
            cols[name] = np.array([float(v) for v in values], dtype=float)
        except ValueError:
            cols[name] = np.array(values, dtype=object)
    return cols


def read_summary(adir):
    import json

    path = os.path.join(adir, "summary.json")
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        return json.load(f)


def analysis_dir(path):
    """Accepts an analysis folder (with summary.json) or a run folder holding analysis/."""
    if os.path.exists(os.path.join(path, "summary.json")):
        return path
    sub = os.path.join(path, "analysis")
    if os.path.exists(os.path.join(sub, "summary.json")):
        return sub
    raise SystemExit("gasgrain plots: %s holds no summary.json (run `gasgrain analyze` first)" % path)


def load_grains(adir, filename):
    """grains/<file>: float32 records (x, y, r in mm, label) -> (x, y, r, label) arrays."""
    data = np.fromfile(os.path.join(adir, "grains", filename), dtype="<f4").reshape(-1, 4)
    return data[:, 0], data[:, 1], data[:, 2], data[:, 3].astype(int)


def grains_index(adir):
    path = os.path.join(adir, "grains", "index.csv")
    if not os.path.exists(path):
        return None
    return read_csv(path)


def render_grains(x, y, r, label, x0, x1, y0, y1, px_mm, colour_by_label=False, levels=6):
    """Rasterises discs to an RGB float image (rows from the top), pixels of px_mm millimetres.

    Discs are stamped on a finer grid (pixel-centre test) and averaged down, so each pixel carries the
    covered area fraction; grains much smaller than a pixel become grey levels of the local solid
    fraction. `levels` quantises the greys (smaller, cleaner PNGs).
    """
    nxp = max(1, int(round((x1 - x0) / px_mm)))
    nyp = max(1, int(round((y1 - y0) / px_mm)))
    rmean = float(np.mean(r)) if len(r) else px_mm
    ss = int(min(8, max(1, np.ceil(px_mm / (0.6 * rmean)))))
    fine = px_mm / ss
    fx, fy = nxp * ss, nyp * ss
    keep = (x + r > x0) & (x - r < x1) & (y + r > y0) & (y - r < y1)
    x, y, r, label = x[keep], y[keep], r[keep], label[keep]
    groups = sorted(set(label.tolist())) if colour_by_label else [None]
    img = np.ones((nyp, nxp, 3))
    m = int(np.ceil(r.max() / fine)) + 1 if len(r) else 0
    for g in groups:
        sel = np.ones(len(x), bool) if g is None else (label == g)
        gx, gy, gr = (x[sel] - x0) / fine, (y[sel] - y0) / fine, r[sel] / fine
        ci, cj = np.floor(gx).astype(int), np.floor(gy).astype(int)
        cov = np.zeros(fx * fy, dtype=np.float32)
        for di in range(-m, m + 1):
            for dj in range(-m, m + 1):
                pi, pj = ci + di, cj + dj
                inside = (pi >= 0) & (pi < fx) & (pj >= 0) & (pj < fy)
                d2 = (pi + 0.5 - gx) ** 2 + (pj + 0.5 - gy) ** 2
                hit = inside & (d2 <= gr * gr)
                cov[pj[hit] * fx + pi[hit]] = 1.0
        cov = cov.reshape(fy, fx).reshape(nyp, ss, nxp, ss).mean(axis=(1, 3))
        if levels:
            cov = np.round(cov * (levels - 1)) / (levels - 1)
        col = np.array(label_colour(-1 if g is None else g))
        img = img * (1 - cov[..., None]) + cov[..., None] * col
    return img[::-1]  # row 0 at the top


def save(fig, path):
    """Saves at DPI; if the PNG is over MAX_PNG_BYTES, re-saves it with an adaptive palette (Pillow,
    which matplotlib itself depends on)."""
    fig.savefig(path, dpi=DPI)
    matplotlib.pyplot.close(fig)
    if os.path.getsize(path) > MAX_PNG_BYTES:
        try:
            from PIL import Image

            im = Image.open(path).convert("RGB")
            im.quantize(colors=64, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)
        except Exception as exc:  # pragma: no cover
            sys.stderr.write("gasgrain plots: %s is large (%d bytes) and could not be reduced: %s\n"
                             % (path, os.path.getsize(path), exc))
    return path


def nearest_times(available, wanted, tol):
    """Indices into `available` nearest to each wanted time (within tol), without repeats."""
    out = []
    for w in wanted:
        i = int(np.argmin(np.abs(available - w)))
        if abs(available[i] - w) <= tol and i not in out:
            out.append(i)
    return out
