// gasgrain_siconos [--states pile-100,pile-200,pile-400] [--solvers lemke,pivot,pgs,psor,cpg,newton-fb]
//                  [--tolerances 1e-4,1e-6,1e-8] [--errors 0.1,0.01,1e-4] [--repeat 3] [--max-rows 6000]
//                  [--json FILE] [--fclib DIR]
// Siconos's LCP solvers against this engine's on the same problems: the LCP of the next step of
// each stored hard state (`gasgrain state make NAME`), 0 <= p _|_ W p + q >= 0 with W = J M^-1 J^T
// and q = J v_free + b, taken from one engine step of the state solved to rounding by the Newton
// solver (its impulses and velocities are the reference). Every solver starts from p = 0 (the
// engine's runs warm-start; here the problem is the same for all). Per solver and tolerance: the
// wall time (median of --repeat; one run when it takes > 2 s), the iterations, the contact error of docs/MODEL.md §6.4 in units
// of g h, and the largest grain-velocity error against the reference in g h. Siconos's tolerance
// is on its own error (lcp_compute_error, relative to |q|); the engine's Gauss-Seidel runs stop on
// the contact error (--errors, in g h) and Newton ends at rounding: compare points at the same
// contact error, not at the same nominal tolerance. Siconos's LCP drivers take a dense W, so the
// states are limited to --max-rows rows (W is 8 n^2 bytes). One thread: Siconos's solvers are
// serial, and so is the engine's sequential Gauss-Seidel.
// --fclib DIR (a build with libfclib-dev) also writes each state's problem as an fclib file,
// DIR/STATE.hdf5, for any solver that reads the Friction Contact Library's format: the local 2-D
// problem (spacedim 2, one normal and one tangential component per contact, mu = 0, so the cone is
// the half-line r_T = 0, r_N >= 0 and the problem is this LCP), W = H^T M^-1 H sparse, q = H^T v_free + b,
// and the reference solution (r, u); the file is read back and the solution's natural-map error on the
// read problem printed (fclib's own merit function has no 2-D case). Sparse, so written at any size (not limited by --max-rows).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fmt/format.h>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "bench/bench_args.hpp"
#include "bench/bench_common.hpp"
#include "bench/reference_step.hpp"
#include "engine/world.hpp"
#include "io/checkpoint.hpp"
#include "io/scene_file.hpp"
#include "solvers/contact/contact_error.hpp"
#include "solvers/contact/gauss_seidel.hpp"
#include "solvers/contact/newton.hpp"
#include "tools/driver/hard_states.hpp"

#ifdef GASGRAIN_HAVE_FCLIB
#include <Eigen/SparseCore>
extern "C" {
#include <fclib.h>
}
#endif
extern "C" {
#include <LCP_Solvers.h>
#include <LinearComplementarityProblem.h>
#include <NonSmoothDrivers.h>
#include <NumericsMatrix.h>
#include <SolverOptions.h>
#include <lcp_cst.h>
}

namespace {

using namespace gg;

using bench::splitList;

// v += M^-1 J^T p, the rows' impulses set to p (gauss_seidel.hpp's per-row update, in row order).
void applyImpulses(std::vector<ContactRow> &rows, const std::vector<double> &p, const std::vector<double> &inv_m,
                   std::vector<Vec2> &v) {
  for (std::size_t k = 0; k < rows.size(); ++k) {
    rows[k].p = p[k];
    applyImpulse(rows[k], v.data(), inv_m.data());
  }
}

// Per grain, its rows and the sign with which each pushes it: -1 as the row's i, +1 as its j.
std::vector<std::vector<std::pair<uint32_t, double>>> rowsOfGrains(const std::vector<ContactRow> &rows, std::size_t ng) {
  std::vector<std::vector<std::pair<uint32_t, double>>> of_grain(ng);
  for (std::size_t k = 0; k < rows.size(); ++k) {
    of_grain[rows[k].i].push_back({static_cast<uint32_t>(k), -1.0});
    if (rows[k].j >= 0) of_grain[rows[k].j].push_back({static_cast<uint32_t>(k), 1.0});
  }
  return of_grain;
}

struct Problem {
  std::string state;
  std::vector<ContactRow> rows;  // the step's rows, impulses the reference's
  std::vector<Vec2> v_free, v_ref;
  std::vector<double> inv_m;
  std::vector<double> W;  // dense, column-major (symmetric)
  std::vector<double> q;
  double gh = 0;  // g h (m/s)
};

Problem makeProblem(const HardState &hs) {
  bench::ReferenceStep r = bench::referenceStep(hs);
  // The reference's own error is printed with the table; one that stopped short of rounding is
  // still the best-converged solution here (its error shows how far the comparison can go).
  if (!r.converged)
    std::cerr << fmt::format("gasgrain_siconos: {}: the reference Newton solve stopped on its cap\n", hs.name);
  Problem pb;
  pb.state = hs.name;
  pb.rows = std::move(r.rows);
  pb.v_free = std::move(r.v_free);
  pb.v_ref = std::move(r.v_ref);
  pb.inv_m = std::move(r.inv_m);
  pb.gh = r.gh;
  const std::size_t n = pb.rows.size();
  pb.q.resize(n);
  for (std::size_t k = 0; k < n; ++k) pb.q[k] = normalVelocity(pb.rows[k], pb.v_free.data()) + pb.rows[k].bias;
  // W_kl = sum over the grains g shared by rows k and l of s_kg s_lg (n_k . n_l) / m_g
  const auto of_grain = rowsOfGrains(pb.rows, pb.v_ref.size());
  pb.W.assign(n * n, 0.0);
  for (std::size_t g = 0; g < of_grain.size(); ++g)
    for (auto [k, sk] : of_grain[g])
      for (auto [l, sl] : of_grain[g]) {
        const ContactRow &a = pb.rows[k], &b = pb.rows[l];
        pb.W[static_cast<std::size_t>(l) * n + k] += sk * sl * (a.nx * b.nx + a.ny * b.ny) * pb.inv_m[g];
      }
  return pb;
}

struct Point {
  std::string solver;
  double tolerance = 0;  // Siconos: its own; engine GS: contact error in g h; Newton: rounding
  double ms = 0;
  int iterations = 0;
  int info = 0;  // 0: converged by the solver's own rule
  double error_gh = 0, velocity_error_gh = 0;
};

// The contact error and velocity error of impulses p.
void measure(const Problem &pb, const std::vector<double> &p, Point &pt) {
  std::vector<ContactRow> rows = pb.rows;
  std::vector<Vec2> v = pb.v_free;
  applyImpulses(rows, p, pb.inv_m, v);
  pt.error_gh = contactError(rows, v).max_abs / pb.gh;
  pt.velocity_error_gh = bench::maxVelocityError(v, pb.v_ref) / pb.gh;
}

struct SiconosSolver {
  const char *name;
  int id;
  int max_iter;
};
// Iteration caps: a dense PGS sweep costs n^2, so the iterative ones are capped at 5 000 sweeps
// (pile-400: ~25 M multiply-adds a sweep); a capped run is reported as not converged.
constexpr SiconosSolver kSiconos[] = {
    {"siconos-lemke", SICONOS_LCP_LEMKE, 100000},      {"siconos-pivot", SICONOS_LCP_PIVOT, 100000},
    {"siconos-pgs", SICONOS_LCP_PGS, 5000},            {"siconos-psor", SICONOS_LCP_PSOR, 5000},
    {"siconos-cpg", SICONOS_LCP_CPG, 5000},            {"siconos-newton-min", SICONOS_LCP_NEWTONMIN, 200},
    {"siconos-newton-fb", SICONOS_LCP_NEWTON_FB_FBLSA, 200},
};

template <class F>
double timeMs(int repeat, F &&f) {
  std::vector<double> ms;
  for (int r = 0; r < repeat; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    if (ms.back() > 2000.0) break;  // seconds-long runs: one is enough against the others' orders of magnitude
  }
  return bench::median(ms);
}

Point runSiconos(const Problem &pb, const SiconosSolver &s, double tol, int repeat) {
  const int n = static_cast<int>(pb.rows.size());
  NumericsMatrix *M = NM_create(NM_DENSE, n, n);
  std::copy(pb.W.begin(), pb.W.end(), M->matrix0);
  LinearComplementarityProblem lcp{n, M, const_cast<double *>(pb.q.data())};
  std::vector<double> z(n), w(n);
  Point pt;
  pt.solver = s.name;
  pt.tolerance = tol;
  pt.ms = timeMs(repeat, [&] {
    std::fill(z.begin(), z.end(), 0.0);
    std::fill(w.begin(), w.end(), 0.0);
    SolverOptions *o = solver_options_create(s.id);
    o->dparam[SICONOS_DPARAM_TOL] = tol;
    o->iparam[SICONOS_IPARAM_MAX_ITER] = s.max_iter;
    pt.info = linearComplementarity_driver(&lcp, z.data(), w.data(), o);
    pt.iterations = o->iparam[SICONOS_IPARAM_ITER_DONE];
    solver_options_delete(o);
  });
  NM_free(M);
  measure(pb, z, pt);
  return pt;
}

template <class Solver>
Point runEngine(const Problem &pb, const char *name, double error_gh, int repeat) {
  Point pt;
  pt.solver = name;
  pt.tolerance = error_gh;
  std::vector<double> p(pb.rows.size());
  pt.ms = timeMs(repeat, [&] {
    std::vector<ContactRow> rows = pb.rows;
    for (ContactRow &r : rows) r.p = 0.0;
    std::vector<Vec2> v = pb.v_free;
    ContactSolveParams prm;
    prm.max_sweeps = 1000000;
    prm.tolerance = error_gh > 0 ? 1e-300 : 1e-14;  // GS: the error rule alone; Newton: rounding
    prm.error_tolerance = error_gh > 0 ? error_gh * pb.gh : 0.0;
    Solver s;
    const ContactSolveStats st = s.solve(rows, DetectionOrder{}, v, pb.inv_m, prm);
    pt.iterations = st.sweeps;
    pt.info = st.converged ? 0 : 1;
    for (std::size_t k = 0; k < rows.size(); ++k) p[k] = rows[k].p;
  });
  measure(pb, p, pt);
  return pt;
}

#ifdef GASGRAIN_HAVE_FCLIB
// The problem as an fclib local 2-D problem with mu = 0 (see the top of this file); returns the
// natural-map error of the reference solution read back from the file, m/s (< 0: the write or the
// read failed).
double writeFclib(const Problem &pb, const std::string &path) {
  const std::size_t nc = pb.rows.size(), m = 2 * nc;
  // Per grain its rows and signs; per row the normal and the tangent t = (-n_y, n_x).
  const auto of_grain = rowsOfGrains(pb.rows, pb.v_ref.size());
  auto dir = [&](uint32_t k, int a) -> Vec2 {
    const ContactRow &r = pb.rows[k];
    return a == 0 ? Vec2{r.nx, r.ny} : Vec2{-static_cast<double>(r.ny), r.nx};
  };
  std::vector<Eigen::Triplet<double, int>> t;
  for (std::size_t g = 0; g < of_grain.size(); ++g)
    for (const auto &[k, sk] : of_grain[g])
      for (const auto &[l, sl] : of_grain[g])
        for (int a = 0; a < 2; ++a)
          for (int b = 0; b < 2; ++b)
            t.emplace_back(static_cast<int>(2 * k + a), static_cast<int>(2 * l + b),
                           sk * sl * dot(dir(k, a), dir(l, b)) * pb.inv_m[g]);
  Eigen::SparseMatrix<double, Eigen::ColMajor, int> W(static_cast<int>(m), static_cast<int>(m));
  W.setFromTriplets(t.begin(), t.end());
  W.makeCompressed();
  std::vector<double> q(m), mu(nc, 0.0), r(m, 0.0), u(m, 0.0);
  for (std::size_t k = 0; k < nc; ++k) {
    const ContactRow &row = pb.rows[k];
    const Vec2 vi = pb.v_free[row.i], vj = row.j >= 0 ? pb.v_free[row.j] : Vec2{0.0, 0.0};
    q[2 * k] = pb.q[k];
    q[2 * k + 1] = dot(dir(static_cast<uint32_t>(k), 1), vj - vi);
    r[2 * k] = row.p;
  }
  for (int c = 0; c < W.outerSize(); ++c)
    for (Eigen::SparseMatrix<double, Eigen::ColMajor, int>::InnerIterator it(W, c); it; ++it)
      u[static_cast<std::size_t>(it.row())] += it.value() * r[static_cast<std::size_t>(c)];
  for (std::size_t a = 0; a < m; ++a) u[a] += q[a];
  std::string title = "gasgrain " + pb.state, description =
      "next step of gasgrain's stored state " + pb.state + " (frictionless discs, Newton restitution, velocity "
      "level): mu = 0, so the local 2-D problem is the LCP 0 <= r_N _|_ u_N >= 0 with r_T = 0; velocities in m/s, "
      "impulses in N s",
      math = "W = H^T M^-1 H positive semi-definite, singular where the packing is hyperstatic (the impulses are not "
             "unique, the velocities are)";
  fclib_info info{title.data(), description.data(), math.data()};
  fclib_matrix fw{};
  fw.nzmax = static_cast<int>(W.nonZeros());
  fw.m = fw.n = static_cast<int>(m);
  fw.p = W.outerIndexPtr();
  fw.i = W.innerIndexPtr();
  fw.x = W.valuePtr();
  fw.nz = -1;  // compressed columns
  fclib_local prob{};
  prob.W = &fw;
  prob.mu = mu.data();
  prob.q = q.data();
  prob.spacedim = 2;
  prob.info = &info;
  std::remove(path.c_str());  // fclib appends to an existing file
  if (!fclib_write_local(&prob, path.c_str())) return -1;
  fclib_solution sol{};
  sol.u = u.data();
  sol.r = r.data();
  if (!fclib_write_solution(&sol, path.c_str())) return -1;
  // Read back and check what was written (fclib's own merit function has no 2-D case): the natural-map
  // error max_k |min(u_N, W_NN r_N)| of the read solution on the read problem, in m/s, and r_T = 0.
  fclib_local *back = fclib_read_local(path.c_str());
  fclib_solution *sback = fclib_read_solution(path.c_str());
  if (!back || !sback || !back->W || back->W->nz != -1 || back->W->n != static_cast<int>(m)) return -1;
  std::vector<double> ub(back->q, back->q + m), diag(m, 0.0);
  const fclib_matrix &bw = *back->W;
  for (int c = 0; c < bw.n; ++c)
    for (int k = bw.p[c]; k < bw.p[c + 1]; ++k) {
      ub[static_cast<std::size_t>(bw.i[k])] += bw.x[k] * sback->r[c];
      if (bw.i[k] == c) diag[static_cast<std::size_t>(c)] = bw.x[k];
    }
  double merit = 0;
  for (std::size_t k = 0; k < nc; ++k) {
    merit = std::max(merit, std::fabs(std::min(ub[2 * k], diag[2 * k] * sback->r[2 * k])));
    merit = std::max(merit, std::fabs(sback->r[2 * k + 1]) * diag[2 * k + 1]);
  }
  fclib_delete_local(back);  // frees the struct too
  fclib_delete_solutions(sback, 1);
  return merit;
}
#endif

}  // namespace

int main(int argc, char **argv) {
  std::string states = "pile-100,pile-200,pile-400", tolerances = "1e-4,1e-6,1e-8", errors = "0.1,0.01,1e-4";
  std::string json_path, fclib_dir;
  // newton-min is left out by default: on pile-100 its iterates overflow (W is singular)
  std::string solvers = "lemke,pivot,pgs,psor,cpg,newton-fb";
  int repeat = 3;
  std::size_t max_rows = 6000;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    auto value = [&]() -> std::string {
      if (a + 1 >= argc) throw std::invalid_argument(arg + " needs a value");
      return argv[++a];
    };
    if (arg == "--states") states = value();
    else if (arg == "--tolerances") tolerances = value();
    else if (arg == "--errors") errors = value();
    else if (arg == "--solvers") solvers = value();
    else if (arg == "--repeat") repeat = std::max(1, std::stoi(value()));
    else if (arg == "--max-rows") max_rows = std::stoul(value());
    else if (arg == "--json") json_path = value();
    else if (arg == "--fclib") fclib_dir = value();
    else if (arg == "--help" || arg == "-h") {
      std::cout << "usage: gasgrain_siconos [--states LIST] [--solvers lemke,pivot,pgs,psor,cpg,newton-min,newton-fb] "
                   "[--tolerances LIST] [--errors LIST (g h)] [--repeat N] "
                   "[--max-rows N] [--json FILE] [--fclib DIR]\n(see the comment at the top of bench/siconos_lcp.cpp and "
                   "bench/README.md)\n";
      return 0;
    } else {
      std::cerr << "gasgrain_siconos: unknown option " << arg << " (--help)\n";
      return 2;
    }
  }
  gg::bench::Workers workers(1);
  std::ostringstream js;
  js << "{\"kind\": \"gasgrain-siconos-lcp\", \"repeat\": " << repeat << ", \"points\": [";
  bool first = true;
  for (const std::string &name : splitList(states)) {
    const HardState *hs = findHardState(name);
    if (!hs) {
      std::cerr << "gasgrain_siconos: unknown state " << name << " (gasgrain state list)\n";
      return 2;
    }
    std::cerr << fmt::format("gasgrain_siconos: {}: one step to rounding (the reference)\n", name);
    const Problem pb = makeProblem(*hs);
    if (!fclib_dir.empty()) {
#ifdef GASGRAIN_HAVE_FCLIB
      std::filesystem::create_directories(fclib_dir);
      const std::string path = fclib_dir + "/" + name + ".hdf5";
      const double merit = writeFclib(pb, path);
      if (merit < 0) {
        std::cerr << fmt::format("gasgrain_siconos: {}: writing or reading back {} failed\n", name, path);
        return 1;
      }
      std::cout << fmt::format("{}: fclib local problem ({} contacts, spacedim 2, mu = 0) in {}; the reference "
                               "solution read back from it has the natural-map error {:.3g} g h\n",
                               name, pb.rows.size(), path, merit / pb.gh);
#else
      std::cerr << "gasgrain_siconos: --fclib: this build has no fclib (apt-get install libfclib-dev, reconfigure)\n";
      return 2;
#endif
    }
    if (pb.rows.size() > max_rows) {
      std::cerr << fmt::format("gasgrain_siconos: {}: {} rows > --max-rows {} (a dense W of {:.1f} GB); skipped\n", name,
                               pb.rows.size(), max_rows, 8e-9 * pb.rows.size() * pb.rows.size());
      continue;
    }
    std::cout << fmt::format("\n{}: {} rows, {} grains, g h = {:.3g} m/s; every solver from p = 0\n\n", name,
                             pb.rows.size(), pb.v_ref.size(), pb.gh);
    std::cout << "| solver | tolerance | ms | iterations | converged | contact error (g h) | velocity error (g h) |\n"
                 "|---|---|---|---|---|---|---|\n";
    std::vector<Point> pts;
    std::cerr << fmt::format("gasgrain_siconos: {}: the engine's solvers\n", name);
    pts.push_back(runEngine<NewtonSolver>(pb, "newton", 0.0, repeat));
    for (const std::string &e : splitList(errors)) pts.push_back(runEngine<SequentialGS>(pb, "sequential", std::stod(e), repeat));
    const std::vector<std::string> wanted = splitList(solvers);
    for (const SiconosSolver &s : kSiconos)
      for (const std::string &t : splitList(tolerances)) {
        if (std::find(wanted.begin(), wanted.end(), std::string(s.name).substr(8)) == wanted.end()) break;
        std::cerr << fmt::format("gasgrain_siconos: {}: {} to {}\n", name, s.name, t);
        const Point &p = pts.emplace_back(runSiconos(pb, s, std::stod(t), repeat));
        std::cerr << fmt::format("gasgrain_siconos:   {:.1f} ms, {} iterations, info {}, error {:.3g} g h\n", p.ms,
                                 p.iterations, p.info, p.error_gh);
        if (s.id == SICONOS_LCP_LEMKE || s.id == SICONOS_LCP_PIVOT) break;  // direct: one tolerance is enough
      }
    for (const Point &p : pts) {
      std::cout << fmt::format("| {} | {:g} | {:.2f} | {} | {} | {:.3g} | {:.3g} |\n", p.solver, p.tolerance, p.ms,
                               p.iterations, p.info == 0 ? "yes" : fmt::format("no ({})", p.info), p.error_gh,
                               p.velocity_error_gh);
      js << (first ? "" : ",") << fmt::format(
                "\n {{\"state\": \"{}\", \"rows\": {}, \"solver\": \"{}\", \"tolerance\": {:g}, \"ms\": {:.4f}, "
                "\"iterations\": {}, \"info\": {}, \"contact_error_gh\": {:.6g}, \"velocity_error_gh\": {:.6g}}}",
                name, pb.rows.size(), p.solver, p.tolerance, p.ms, p.iterations, p.info, p.error_gh, p.velocity_error_gh);
      first = false;
    }
    std::cout << std::flush;
  }
  js << "\n]}\n";
  if (!json_path.empty()) std::ofstream(json_path) << js.str();
  return 0;
}
