#!/usr/bin/env python3
"""Checks of the study tools' arithmetic on inputs made here with known answers:
tools/ensemble-accuracy (deviations in ensemble spreads, their noise, the cheapest setting within one
spread), tools/strip-balance (grains and rows per strip) and tools/state-study's report (the growth
exponent with height, the error columns, the cost-error figure)."""
import json
import os
import subprocess
import sys
import tempfile
import unittest

try:
    import h5py
    import numpy as np
except ImportError:  # a python without Debian's packages: the system's has them (tools/setup.sh)
    exe = os.environ.get("GASGRAIN_PYTHON") or "/usr/bin/python3"
    if os.path.exists(exe) and os.path.realpath(exe) != os.path.realpath(sys.executable):
        os.execv(exe, [exe] + sys.argv)
    raise

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
OBS = ["breakthrough_s", "growth_bulk_max_per_s", "growth_interface_max_per_s", "p_bottom_max_kPa",
       "mean_vy_min_mm_s", "mean_k_cm_at_0.1_s", "mean_k_cm_at_0.2_s"]


def write_setting(out, name, means, std, cpu_s, n=8):
    d = os.path.join(out, name)
    members = [f"m{k:02d}" for k in range(1, n + 1)]
    e = {"kind": "gasgrain-ensemble", "members": members, "n_members": n}
    for key in OBS:
        e[key] = {"mean": means.get(key, 1.0), "std": std, "n": n, "values": []}
    for m in members:
        os.makedirs(os.path.join(d, m))
        with open(os.path.join(d, m, "run_summary.json"), "w") as f:
            # wall time in the opposite order: the cheapest is chosen by CPU time
            json.dump({"wall_s": 1000.0 - cpu_s, "cpu_s": cpu_s, "steps": 1000, "sweeps_mean": 50.0}, f)
    with open(os.path.join(d, "ensemble.json"), "w") as f:
        json.dump(e, f)


class EnsembleAccuracy(unittest.TestCase):
    def test_deviation_in_spreads_and_the_cheapest_within_one(self):
        with tempfile.TemporaryDirectory() as out:
            write_setting(out, "backward-euler-h5e-6", {"breakthrough_s": 0.15}, 0.01, 400.0)
            # 2 spreads late, k at 0.1 s half a spread high; cheap
            write_setting(out, "backward-euler-h2e-5", {"breakthrough_s": 0.17, "mean_k_cm_at_0.1_s": 1.005},
                          0.01, 100.0)
            # within a spread everywhere, dearer
            write_setting(out, "backward-euler-h1e-5", {"breakthrough_s": 0.152}, 0.01, 200.0)
            subprocess.run([os.path.join(ROOT, "tools", "ensemble-accuracy"), "--report-only", "--out", out,
                            "--steps", "5e-6,1e-5,2e-5", "--schemes", "backward-euler"],
                           check=True, stdout=subprocess.DEVNULL)
            with open(os.path.join(out, "accuracy_spread.json")) as f:
                j = json.load(f)
            by_h = {r["h_s"]: r["observables"] for r in j["settings"]}
            self.assertAlmostEqual(by_h[2e-5]["breakthrough_s"]["deviation_spreads"], 2.0, places=9)
            self.assertAlmostEqual(by_h[2e-5]["mean_k_cm_at_0.1_s"]["deviation_spreads"], 0.5, places=9)
            self.assertAlmostEqual(by_h[1e-5]["breakthrough_s"]["deviation_spreads"], 0.2, places=9)
            self.assertAlmostEqual(by_h[5e-6]["breakthrough_s"]["deviation_spreads"], 0.0, places=12)
            # two means of 8 members with equal spreads: sqrt(1/8 + 1/8)
            self.assertAlmostEqual(by_h[2e-5]["breakthrough_s"]["noise_spreads"], 0.5, places=12)
            cheapest = j["cheapest_within_one_spread"]
            self.assertEqual(cheapest["breakthrough_s"]["h_s"], 1e-5)
            self.assertEqual(cheapest["mean_k_cm_at_0.1_s"]["h_s"], 2e-5)
            self.assertTrue(os.path.exists(os.path.join(out, "accuracy_spread.png")))

    def test_a_missing_reference_is_refused(self):
        with tempfile.TemporaryDirectory() as out:
            write_setting(out, "backward-euler-h1e-5", {}, 0.01, 200.0)
            r = subprocess.run([os.path.join(ROOT, "tools", "ensemble-accuracy"), "--report-only", "--out", out],
                               capture_output=True, text=True)
            self.assertNotEqual(r.returncode, 0)
            self.assertIn("no reference ensemble", r.stderr)


class StripBalance(unittest.TestCase):
    def test_grains_and_rows_per_strip(self):
        with tempfile.TemporaryDirectory() as run:
            os.makedirs(os.path.join(run, "snapshots"))
            r = 0.01
            # 30 free grains in the left half, 10 in the right, all > 2 d apart and from the walls;
            # then two touching pairs in the left half: 34 | 10 grains, 2 | 0 rows
            xs = [0.05 + 0.06 * (k % 7) for k in range(30)] + [0.55 + 0.06 * (k % 7) for k in range(10)]
            ys = [0.05 + 0.06 * (k // 7) for k in range(30)] + [0.05 + 0.06 * (k // 7) for k in range(10)]
            xs += [0.10, 0.12, 0.30, 0.32]
            ys += [0.80, 0.80, 0.80, 0.80]
            with h5py.File(os.path.join(run, "snapshots", "snap_000000.h5"), "w") as f:
                g = f.create_group("grains")
                g["x"], g["y"], g["r"] = np.array(xs), np.array(ys), np.full(len(xs), r)
                f.attrs["t"], f.attrs["cell_width"], f.attrs["cell_height"] = 0.1, 1.0, 1.0
            js = os.path.join(run, "balance.json")
            subprocess.run([os.path.join(ROOT, "tools", "strip-balance"), run, "--ranks", "2", "--json", js],
                           check=True, stdout=subprocess.DEVNULL)
            with open(js) as f:
                row = json.load(f)["rows"][0]
            self.assertAlmostEqual(row["grain_imbalance"], 34 / 22, places=12)
            self.assertAlmostEqual(row["row_imbalance"], 2.0, places=12)
            self.assertAlmostEqual(row["rows_per_rank"], 1.0, places=12)


def bench_entry(state, solver, sweeps, v_err, c_err=0.01, converged=1):
    return {"name": f"BM_StateSolve/{state}/{solver}/iterations:3/process_time/manual_time", "step_ms": 2.0 * sweeps,
            "sweeps": sweeps, "contact_error_max_gh": c_err, "velocity_error_max_gh": v_err, "converged": converged}


class StateStudy(unittest.TestCase):
    def test_growth_exponents_and_errors_of_made_up_results(self):
        with tempfile.TemporaryDirectory() as out:
            # sweeps = 3 layers^2 for gs and 4 layers^0.25 for newton; gs capped on the tallest pile
            entries = []
            for layers in (100, 200, 400):
                entries.append(bench_entry(f"pile-{layers}", "gs", 3.0 * layers ** 2, 0.5, converged=int(layers < 400)))
                entries.append(bench_entry(f"pile-{layers}", "newton", 4.0 * layers ** 0.25, 0.0))
            with open(os.path.join(out, "states-1e-6.json"), "w") as f:
                json.dump({"benchmarks": entries}, f)
            r = subprocess.run([sys.executable, os.path.join(ROOT, "tools", "state-study"), "--states",
                                "pile-100,pile-200,pile-400", "--solvers", "gs,newton", "--errors", "1e-6", "--out", out,
                                "--report-only", "--plot", os.path.join(out, "curves.png")],
                               check=True, capture_output=True, text=True)
            self.assertIn("| gs | >= 2.00 |", r.stdout)  # a capped pile makes it a lower bound
            self.assertIn("| newton | 0.25 |", r.stdout)
            self.assertIn("| pile-400 | gs | 960000.00 | 480000.0 | 0.01 | 0.5 | no |", r.stdout)
            self.assertGreater(os.path.getsize(os.path.join(out, "curves.png")), 1000)


if __name__ == "__main__":
    unittest.main()
