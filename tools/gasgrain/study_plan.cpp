#include "tools/gasgrain/study_plan.hpp"

#include <fmt/format.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <stdexcept>

#include "io/scene_file.hpp"

namespace gg::study {

namespace {

// The accuracy study's converged reference: tighter than the tightest setting of every knob it
// measures (contact tolerance 1e-6, time step 2.5e-6 s), on the default grid with the direct
// pressure solver. Its sweep cap is raised so that the tight tolerance is met, not capped.
constexpr double kAccuracyRefTolerance = 1e-7;
constexpr double kAccuracyRefStep = 1.25e-6;  // (s)
constexpr int kRefMaxSweeps = 100000;
// The solver study's reference: sequential Gauss-Seidel (one deterministic sweep order) to this
// tolerance, with the direct pressure solver.
constexpr double kSolversRefTolerance = 1e-7;

// Default end times (s) of the studies that do not run their scenes to time.end.
constexpr double kSolversEnd = 0.01, kSolversEndSmall = 0.002;
constexpr double kAccuracyEnd = 0.05, kAccuracyEndSmall = 0.01;
constexpr double kRestitutionEnd = 0.25;  // the paper's Fig. 20 times are 0.125 and 0.25 s
// The small comparison studies (density, interfaces, restitution, bands) end at the small main run's
// breakthrough: nucleation, growth and the first bubbles, 2-8 minutes per member on one core.
constexpr double kComparisonEndSmall = 0.15;
// The ensemble: the main run's end times (s), and its perturbation (units of the grain's own
// diameter), some 1e-13 m: far below every physical scale, so that the members are equivalent runs.
constexpr double kEnsembleEnd = 0.7, kEnsembleEndSmall = 0.3;
constexpr double kEnsemblePerturbation = 1e-9;
constexpr int kEnsembleMaxMembers = 999;

// "1e-2" for 0.01, "2.5e-6" for 2.5e-6: short names for directories and labels.
std::string sci(double x) {
  const int e = static_cast<int>(std::floor(std::log10(x) + 1e-9));
  if (e >= -1 && e <= 2) return fmt::format("{}", x);
  std::string m = fmt::format("{:.6e}", x);  // "2.500000e-06"
  const std::size_t at = m.find('e');
  std::string mant = m.substr(0, at);
  while (mant.back() == '0') mant.pop_back();
  if (mant.back() == '.') mant.pop_back();
  return fmt::format("{}e{}", mant, std::stoi(m.substr(at + 1)));
}

struct Builder {
  StudyPlan plan;
  StudyMember &add(std::string dir, std::string group, std::string label, std::string scene,
                   std::vector<std::string> sets = {}, int threads = 0) {
    StudyMember m;
    m.dir = std::move(dir);
    m.group = std::move(group);
    m.label = std::move(label);
    m.scene = std::move(scene);
    m.sets = std::move(sets);
    m.threads = threads;
    plan.members.push_back(std::move(m));
    return plan.members.back();
  }
};

void physics(Builder &b, const StudyOptions &o) {
  const bool s = o.small;
  const std::string main = s ? "flip-small-long" : "flip";
  StudyPlan &p = b.plan;
  p.kind = StudyKind::Physics;
  if (s && o.name != "main") p.until = kComparisonEndSmall;  // the small comparison studies
  if (o.name == "main") {
    p.summary = s ? "the small main run: ~10k polystyrene grains flipped (flip-small-long) to 0.3 s"
                  : "the paper's main run: 160k polystyrene grains flipped (flip) to 0.7 s";
    b.add("main", "main", "main", main);
  } else if (o.name == "density") {
    p.summary = "density: polystyrene (1050 kg/m^3) vs glass (2500 kg/m^3) on the same packing";
    b.add("polystyrene", "density", "polystyrene", main);
    b.add("glass", "density", "glass", s ? "flip-small-glass" : "flip-glass");
  } else if (o.name == "interfaces") {
    p.summary = "initial interfaces: A (translated, flat bottom layer), B (trimmed, then flipped), C (flipped)";
    b.add("A", "interface", "A", s ? "flip-small-a" : "flip-a");
    b.add("B", "interface", "B", s ? "flip-small-b" : "flip-b");
    b.add("C", "interface", "C", main);
  } else if (o.name == "restitution") {
    p.summary = s ? "restitution e = 1.0, 0.95, 0.8, 0.5, 0.2, 0.05 on the small main run (snapshots at 0.075 and 0.125 s)"
                  : "restitution e = 1.0, 0.95, 0.8, 0.5, 0.2, 0.05 on the main run (snapshots at 0.125 and 0.25 s: Fig. 20)";
    if (!s) p.until = kRestitutionEnd;
    p.strip_times = s ? std::vector<double>{0.075, 0.125} : std::vector<double>{0.125, 0.25};
    for (const char *e : {"1.0", "0.95", "0.8", "0.5", "0.2", "0.05"}) {
      StudyMember &m = b.add(fmt::format("e-{}", e), "restitution", fmt::format("e = {}", e), main,
                             {fmt::format("contacts.restitution={}", e)});
      m.value = std::stod(e);
    }
  } else if (o.name == "bands") {
    p.summary = s ? "the banded run, small: glass 210 um grains in 2 mm coloured bands (bands-small) to 0.15 s"
                  : "the banded run: glass 210 um grains in 2 mm coloured bands (bands) to 0.7 s";
    b.add("bands", "bands", "bands", s ? "bands-small" : "bands");
  }
}

void ensemble(Builder &b, const StudyOptions &o) {
  StudyPlan &p = b.plan;
  p.kind = StudyKind::Physics;
  p.ensemble = true;
  p.until = o.small ? kEnsembleEndSmall : kEnsembleEnd;
  const int n = o.members_given ? o.members : kEnsembleMembers;
  if (n < 1 || n > kEnsembleMaxMembers)
    throw std::invalid_argument(fmt::format("--members {}: an ensemble needs at least 1 member and at most {}", n,
                                            kEnsembleMaxMembers));
  const std::string scene = o.small ? "flip-small-long" : "flip";
  const bool packings = o.perturb == "packing";
  if (!o.perturb.empty() && !packings && o.perturb != "positions")
    throw std::invalid_argument(fmt::format("--perturb {}: positions or packing", o.perturb));
  p.summary = packings ? fmt::format("ensemble: {} runs of {}, each on its own packing drawn from the same distribution "
                                     "(the packing scene with grains.seed = 1 .. {})",
                                     n, scene, n)
                       : fmt::format("ensemble: {} runs of {} whose initial grains differ by {} d (seeds 1 .. {})", n,
                                     scene, kEnsemblePerturbation, n);
  const int width = std::max<int>(2, static_cast<int>(std::to_string(n).size()));
  for (int k = 1; k <= n; ++k) {
    std::vector<std::string> sets =
        packings ? std::vector<std::string>{fmt::format("grains.packing_seed={}", k)}
                 : std::vector<std::string>{fmt::format("grains.perturbation={}", kEnsemblePerturbation),
                                            fmt::format("grains.perturbation_seed={}", k)};
    StudyMember &m = b.add(fmt::format("m{:0{}}", k, width), "ensemble",
                           (packings ? "packing seed " : "seed ") + std::to_string(k), scene, std::move(sets));
    m.value = k;
  }
}

void solvers(Builder &b, const StudyOptions &o) {
  StudyPlan &p = b.plan;
  p.kind = StudyKind::Solvers;
  p.until = o.small ? kSolversEndSmall : kSolversEnd;
  p.summary = "contact and pressure solvers on flip-small over a short time: time per step, sweeps or "
              "iterations per step, differences from a tight-tolerance reference";
  // Rows every 10 steps for the differences along the series; no frames, no interval snapshots.
  p.sets = {"output.frame_interval=0", "output.snapshot_interval=0", "output.series_interval=1e-4"};
  const std::string scene = "flip-small";
  StudyMember &ref = b.add("reference", "reference", fmt::format("sequential GS, tol {}", sci(kSolversRefTolerance)),
                           scene,
                           {"contacts.solver=sequential", fmt::format("contacts.tolerance={}", kSolversRefTolerance),
                            fmt::format("contacts.max_sweeps={}", kRefMaxSweeps)});
  ref.reference = true;
  b.add("contact-sequential", "contact solver", "sequential GS", scene, {"contacts.solver=sequential"});
  b.add("contact-coloured-1w", "contact solver", "coloured GS, 1 worker", scene, {"contacts.solver=coloured"}, 1);
  b.add("contact-coloured-2w", "contact solver", "coloured GS, 2 workers", scene, {"contacts.solver=coloured"}, 2);
  b.add("contact-banded", "contact solver", "banded coloured GS", scene, {"contacts.solver=banded"});
  b.add("contact-strip", "contact solver", "strip GS", scene, {"contacts.solver=strip"});
  b.add("contact-jacobi", "contact solver", "relaxed Jacobi", scene, {"contacts.solver=jacobi"});
  b.add("contact-apgd", "contact solver", "APGD (Nesterov)", scene, {"contacts.solver=apgd"});
  for (const char *w : {"1.0", "1.5", "1.8"}) {
    StudyMember &m = b.add(fmt::format("relax-{}", w), "over-relaxation", fmt::format("coloured GS, w = {}", w), scene,
                           {"contacts.solver=coloured", fmt::format("contacts.relaxation={}", w)});
    m.value = std::stod(w);
  }
  b.add("pressure-cholmod", "pressure solver", "cholmod simplicial", scene, {"gas.solver=cholmod", "gas.supernodal=false"});
  b.add("pressure-cholmod-supernodal", "pressure solver", "cholmod supernodal", scene,
        {"gas.solver=cholmod", "gas.supernodal=true"});
  b.add("pressure-umfpack", "pressure solver", "umfpack", scene, {"gas.solver=umfpack"});
  b.add("pressure-cg", "pressure solver", "cg", scene, {"gas.solver=cg"});
  for (int lag : {1, 5, 20}) {
    StudyMember &m = b.add(fmt::format("pressure-cg-lagged-{}", lag), "pressure solver", fmt::format("cg-lagged, N = {}", lag),
                           scene, {"gas.solver=cg-lagged", fmt::format("gas.lag={}", lag)});
    m.value = lag;
  }
}

void accuracy(Builder &b, const StudyOptions &o) {
  StudyPlan &p = b.plan;
  p.kind = StudyKind::Accuracy;
  p.until = o.small ? kAccuracyEndSmall : kAccuracyEnd;
  p.summary = "each accuracy knob alone on flip-small: wall time and error in p_bottom(t), mean_vy(t), <k>(t) and "
              "max overlap against a converged reference";
  p.sets = {"output.frame_interval=0"};
  const std::string scene = "flip-small";
  StudyMember &ref = b.add("reference", "reference",
                           fmt::format("tol {}, h = {} s", sci(kAccuracyRefTolerance), sci(kAccuracyRefStep)), scene,
                           {fmt::format("contacts.tolerance={}", kAccuracyRefTolerance),
                            fmt::format("contacts.max_sweeps={}", kRefMaxSweeps), fmt::format("time.h={}", kAccuracyRefStep)});
  ref.reference = true;
  b.add("baseline", "baseline", "the scene's settings (tol 1e-4, h = 1e-5 s, 40 nodes, cg-lagged)", scene);
  for (double tol : {1e-2, 1e-3, 1e-4, 1e-5, 1e-6}) {
    StudyMember &m = b.add("contact-tol-" + sci(tol), "contact tolerance", "tol " + sci(tol), scene,
                           {fmt::format("contacts.tolerance={}", tol)});
    m.value = tol;
  }
  for (double h : {2e-5, 1e-5, 5e-6, 2.5e-6}) {
    StudyMember &m = b.add("dt-" + sci(h), "time step", "h = " + sci(h) + " s", scene, {fmt::format("time.h={}", h)});
    m.value = h;
  }
  for (int n : {20, 40, 80}) {
    StudyMember &m = b.add(fmt::format("grid-{}", n), "grid", fmt::format("{} nodes across", n), scene,
                           {fmt::format("gas.nodes_across={}", n)});
    m.value = n;
    m.ref_dir = "grid-80";  // the grid changes the model (l = W / n): compared with the finest grid
  }
  for (double tol : {1e-4, 1e-6, 1e-8, 1e-10}) {
    StudyMember &m = b.add("pressure-tol-" + sci(tol), "pressure tolerance", "cg tol " + sci(tol), scene,
                           {"gas.solver=cg", fmt::format("gas.tolerance={}", tol)});
    m.value = tol;
  }
}

}  // namespace

const StudyMember *StudyPlan::reference() const {
  for (const StudyMember &m : members)
    if (m.reference) return &m;
  return nullptr;
}

std::vector<std::pair<std::string, std::string>> studyNames() {
  return {{"main", "the main run (flip to 0.7 s; --small: flip-small-long to 0.3 s)"},
          {"density", "polystyrene vs glass (--small: to 0.15 s)"},
          {"interfaces", "initial interfaces A, B, C (--small: to 0.15 s)"},
          {"restitution", "e = 1.0, 0.95, 0.8, 0.5, 0.2, 0.05 to 0.25 s (--small: to 0.15 s)"},
          {"bands", "the banded run (bands; --small: bands-small to 0.15 s)"},
          {"ensemble", "equivalent runs of the main scene, perturbed by 1e-9 d (--members N, default 8; 0.7 s; --small: 0.3 s)"},
          {"solvers", "contact and pressure solvers: time per step, sweeps, differences (flip-small, 10 ms)"},
          {"accuracy", "accuracy knobs alone: cost against error (flip-small, 50 ms)"}};
}

Scene memberScene(const StudyPlan &plan, const StudyMember &m) {
  std::vector<std::string> sets = plan.sets;
  sets.insert(sets.end(), m.sets.begin(), m.sets.end());
  Scene s = loadScene(m.scene, sets);
  if (plan.until > 0) s.time.end = plan.until;
  return s;
}

std::vector<const StudyMember *> uniqueRuns(const StudyPlan &plan) {
  std::vector<const StudyMember *> out;
  for (const StudyMember &m : plan.members)
    if (std::none_of(out.begin(), out.end(), [&](const StudyMember *u) { return u->dir == m.dir; })) out.push_back(&m);
  return out;
}

StudyPlan makePlan(const StudyOptions &o) {
  Builder b;
  StudyPlan &p = b.plan;
  p.name = o.name;
  p.small = o.small;
  if (o.members_given && o.name != "ensemble")
    throw std::invalid_argument(fmt::format("--members applies to the ensemble study only, not to '{}'", o.name));
  if (o.name == "solvers") solvers(b, o);
  else if (o.name == "accuracy") accuracy(b, o);
  else if (o.name == "ensemble") ensemble(b, o);
  else {
    physics(b, o);
    if (p.members.empty()) {
      std::string names;
      for (const auto &[n, d] : studyNames()) names += (names.empty() ? "" : ", ") + n;
      throw std::invalid_argument(fmt::format("study '{}': no such study (studies: {})", o.name, names));
    }
  }
  if (o.until != 0) {
    if (!(o.until > 0) || !std::isfinite(o.until))
      throw std::invalid_argument(fmt::format("--until = {}: must be a positive, finite end time (s)", o.until));
    p.until = o.until;
  }
  p.threads = o.threads > 0 ? o.threads : tbb::this_task_arena::max_concurrency();
  p.sets.insert(p.sets.end(), o.sets.begin(), o.sets.end());

  // Rows that make the same run share its directory: same resolved scene, same worker count.
  std::vector<std::pair<std::string, std::string>> keys;  // (scene text + workers, dir)
  for (StudyMember &m : p.members) {
    const std::string key = fmt::format("{}\n{}", memberThreads(p, m), sceneToToml(memberScene(p, m)));
    const auto it = std::find_if(keys.begin(), keys.end(), [&](const auto &k) { return k.first == key; });
    if (it != keys.end()) {
      for (StudyMember &other : p.members)
        if (other.ref_dir == m.dir) other.ref_dir = it->second;
      m.dir = it->second;
    } else {
      keys.emplace_back(key, m.dir);
    }
  }

  if (!o.only.empty()) {
    std::vector<StudyMember> kept;
    for (const std::string &name : o.only) {
      const bool known = std::any_of(p.members.begin(), p.members.end(), [&](const StudyMember &m) { return m.dir == name; });
      if (!known) {
        std::string dirs;
        for (const StudyMember *m : uniqueRuns(p)) dirs += (dirs.empty() ? "" : ", ") + m->dir;
        throw std::invalid_argument(fmt::format("--only {}: no member of study '{}' has that name (members: {})", name,
                                                o.name, dirs));
      }
    }
    for (StudyMember &m : p.members)
      if (std::find(o.only.begin(), o.only.end(), m.dir) != o.only.end()) kept.push_back(std::move(m));
    p.members = std::move(kept);
  }
  return p;
}

}  // namespace gg::study
