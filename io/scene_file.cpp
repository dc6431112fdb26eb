// Scene files (TOML, toml++) <-> Scene. One table of fields (kFields) drives reading, writing and the
// "did you mean" search, so a field added to core/scene.hpp needs one row here (and one in
// docs/SCENE.md, which a test checks). Range checks live in one place: validateScene
// (core/scene_validate.cpp); this file checks only syntax, keys and types, and attaches the origin
// (file, built-in scene or --set) and the line of the offending value to every error.
#include "io/scene_file.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <span>
#include <sstream>
#include <toml++/toml.h>

#include "core/errors.hpp"

namespace gg {

namespace detail {
// Defined in the generated builtin_scenes.cpp (cmake/EmbedScenes.cmake): {name, TOML text}, sorted.
std::span<const std::pair<std::string_view, std::string_view>> embeddedScenes();
}  // namespace detail

namespace {

// ---- where a value came from ----------------------------------------------------------------

struct Loc {
  std::string origin;  // file path, "built-in scene X" or "--set k=v"
  int line = 0, column = 0;
};

// Reading context: the origin of the text being read and, per field path, where its value was set
// (so that a range error found later by validateScene can point at the line).
struct Ctx {
  std::string origin;
  bool positions = true;  // false for --set values (their line and column mean nothing)
  std::map<std::string, Loc> *where = nullptr;

  Loc at(const toml::node &n) const {
    if (!positions) return {origin};
    return {origin, static_cast<int>(n.source().begin.line), static_cast<int>(n.source().begin.column)};
  }
  [[noreturn]] void fail(const std::string &path, const toml::node &n, const std::string &allowed) const;
  void record(const std::string &path, const toml::node &n) const {
    if (where) (*where)[path] = at(n);
  }
};

std::string tomlString(std::string_view v);

// Appends `n` as the user would write it in TOML, arrays and tables inline, stopping once `out` is
// longer than `limit`. Arrays and tables are written here, not by streaming them through toml++:
// its formatter (toml_formatter_count_inline_columns, toml++ 3.3) casts log10 of a float below 1,
// or of inf/nan, to size_t and negates INT64_MIN, both undefined behaviour (found by
// tests/fuzz/fuzz_scene; upstream marzer/tomlplusplus PR #276). Single values are streamed as before.
void appendValueText(std::string &out, const toml::node &n, std::size_t limit) {
  if (out.size() > limit) return;
  if (const auto *str = n.as_string()) {
    out += tomlString(str->get());
  } else if (const auto *a = n.as_array()) {
    out += "[ ";
    for (std::size_t k = 0; k < a->size() && out.size() <= limit; ++k) {
      if (k) out += ", ";
      appendValueText(out, *a->get(k), limit);
    }
    out += " ]";
  } else if (const auto *t = n.as_table()) {
    out += "{ ";
    bool first = true;
    for (auto &&[k, v] : *t) {
      if (out.size() > limit) break;
      if (!first) out += ", ";
      first = false;
      out += k.str();
      out += " = ";
      appendValueText(out, v, limit);
    }
    out += " }";
  } else {
    std::ostringstream os;
    os << toml::node_view<const toml::node>(&n);
    out += os.str();
  }
}

// The value as the user would write it in TOML (strings in double quotes), shortened for messages.
std::string valueText(const toml::node &n) {
  std::string s;
  appendValueText(s, n, 80);
  std::replace(s.begin(), s.end(), '\n', ' ');
  if (s.size() > 80) s = s.substr(0, 77) + "...";
  return s;
}

const char *typeName(const toml::node &n) {
  switch (n.type()) {
    case toml::node_type::table: return "a table";
    case toml::node_type::array: return "an array";
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a floating-point number";
    case toml::node_type::boolean: return "a boolean";
    default: return "a date/time";
  }
}

void Ctx::fail(const std::string &path, const toml::node &n, const std::string &allowed) const {
  const Loc l = at(n);
  throw SceneError(path, valueText(n), allowed, l.origin, l.line, l.column);
}

// ---- edit distance for "did you mean" -----------------------------------------------------------

std::size_t editDistance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j)
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] == b[j - 1] ? 0u : 1u)});
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

// The candidate nearest to `word`, or empty when none is near enough to be a plausible typo.
std::string nearest(std::string_view word, std::span<const std::string> candidates) {
  std::string best;
  std::size_t best_d = std::numeric_limits<std::size_t>::max();
  for (const std::string &c : candidates) {
    const std::size_t d = editDistance(word, c);
    if (d < best_d) { best_d = d; best = c; }
  }
  return best_d <= std::max<std::size_t>(2, word.size() / 3) ? best : std::string{};
}

// ---- enums as lowercase strings ---------------------------------------------------------------

template <class E>
struct EnumName {
  E value;
  std::string_view name;
};

constexpr EnumName<GrainSource> kSourceNames[] = {{GrainSource::Lattice, "lattice"},
                                                 {GrainSource::Rain, "rain"},
                                                 {GrainSource::Deposit, "deposit"},
                                                 {GrainSource::Packing, "packing"},
                                                 {GrainSource::List, "list"}};
constexpr EnumName<PackingTransform> kTransformNames[] = {{PackingTransform::None, "none"},
                                                         {PackingTransform::Flip, "flip"},
                                                         {PackingTransform::Translate, "translate"},
                                                         {PackingTransform::FlipTrim, "flip-trim"}};
// The solver names come from the solver lists (core/solver_list.hpp).
#define GG_CONTACT_SOLVER_NAME(kind, name, ...) EnumName<ContactSolverKind>{ContactSolverKind::kind, name},
constexpr EnumName<ContactSolverKind> kContactSolverNames[] = {GG_CONTACT_SOLVERS(GG_CONTACT_SOLVER_NAME)};
#undef GG_CONTACT_SOLVER_NAME
#define GG_PRESSURE_SOLVER_NAME(kind, name) EnumName<PressureSolverKind>{PressureSolverKind::kind, name},
constexpr EnumName<PressureSolverKind> kPressureSolverNames[] = {GG_PRESSURE_SOLVERS(GG_PRESSURE_SOLVER_NAME)};
#undef GG_PRESSURE_SOLVER_NAME
constexpr EnumName<CutoffBasis> kCutoffNames[] = {{CutoffBasis::TwoD, "2d"}, {CutoffBasis::ThreeD, "3d"}};
constexpr EnumName<VelocityAverage> kVelocityNames[] = {{VelocityAverage::Mass, "mass"},
                                                       {VelocityAverage::Flux, "flux"}};
constexpr EnumName<DiameterBasis> kDiameterNames[] = {{DiameterBasis::Mean, "mean"},
                                                     {DiameterBasis::Sauter, "sauter"}};
constexpr EnumName<GasScheme> kGasSchemeNames[] = {{GasScheme::BackwardEuler, "backward-euler"},
                                                  {GasScheme::Bdf2, "bdf2"}};
constexpr EnumName<GasForm> kGasFormNames[] = {{GasForm::Advective, "advective"},
                                              {GasForm::Conservative, "conservative"}};
constexpr EnumName<ContactStopRule> kStopRuleNames[] = {{ContactStopRule::ImpulseChange, "impulse-change"},
                                                       {ContactStopRule::ContactError, "contact-error"}};
constexpr EnumName<ColourBy> kColourNames[] = {{ColourBy::None, "none"},
                                              {ColourBy::Label, "label"},
                                              {ColourBy::Velocity, "velocity"}};

std::span<const EnumName<GrainSource>> enumNames(GrainSource) { return kSourceNames; }
std::span<const EnumName<PackingTransform>> enumNames(PackingTransform) { return kTransformNames; }
std::span<const EnumName<ContactSolverKind>> enumNames(ContactSolverKind) { return kContactSolverNames; }
std::span<const EnumName<PressureSolverKind>> enumNames(PressureSolverKind) { return kPressureSolverNames; }
std::span<const EnumName<CutoffBasis>> enumNames(CutoffBasis) { return kCutoffNames; }
std::span<const EnumName<VelocityAverage>> enumNames(VelocityAverage) { return kVelocityNames; }
std::span<const EnumName<DiameterBasis>> enumNames(DiameterBasis) { return kDiameterNames; }
std::span<const EnumName<GasScheme>> enumNames(GasScheme) { return kGasSchemeNames; }
std::span<const EnumName<GasForm>> enumNames(GasForm) { return kGasFormNames; }
std::span<const EnumName<ColourBy>> enumNames(ColourBy) { return kColourNames; }
std::span<const EnumName<ContactStopRule>> enumNames(ContactStopRule) { return kStopRuleNames; }

template <class E>
std::string enumChoices() {
  std::string s;
  for (const auto &e : enumNames(E{})) s += (s.empty() ? "\"" : ", \"") + std::string(e.name) + "\"";
  return s;
}

// ---- TOML text of values (writing) --------------------------------------------------------------

std::string tomlString(std::string_view v) {
  std::string s = "\"";
  for (unsigned char c : v) {
    switch (c) {
      case '"': s += "\\\""; break;
      case '\\': s += "\\\\"; break;
      case '\n': s += "\\n"; break;
      case '\t': s += "\\t"; break;
      case '\r': s += "\\r"; break;
      default:
        if (c < 0x20 || c == 0x7f) s += fmt::format("\\u{:04X}", c);
        else s += static_cast<char>(c);
    }
  }
  return s + "\"";
}

// Shortest text that reads back to the same double (fmt's round-trip format), always a TOML float.
std::string tomlDouble(double v) {
  std::string s = fmt::format("{}", v);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";  // "n": nan, inf
  return s;
}

std::string toText(bool v) { return v ? "true" : "false"; }
std::string toText(int v) { return fmt::format("{}", v); }
template <class U>
  requires(std::is_unsigned_v<U> && !std::is_same_v<U, bool>)
std::string toText(U v) { return fmt::format("{}", v); }
std::string toText(double v) { return tomlDouble(v); }
std::string toText(const std::string &v) { return tomlString(v); }
template <class E>
  requires std::is_enum_v<E>
std::string toText(E v) {
  for (const auto &e : enumNames(E{}))
    if (e.value == v) return tomlString(e.name);
  return tomlString(fmt::format("invalid({})", static_cast<int>(v)));
}
std::string toText(const std::vector<double> &v) {
  std::string s = "[";
  for (std::size_t k = 0; k < v.size(); ++k) s += (k ? ", " : "") + tomlDouble(v[k]);
  return s + "]";
}
std::string toText(const std::vector<GrainInit> &list) {
  if (list.empty()) return "[]";
  std::string s = "[\n";
  for (const GrainInit &g : list)
    s += fmt::format("  {{ x = {}, y = {}, d = {}, vx = {}, vy = {}, label = {} }},\n", tomlDouble(g.x),
                     tomlDouble(g.y), tomlDouble(g.d), tomlDouble(g.vx), tomlDouble(g.vy), g.label);
  return s + "]";
}

// ---- reading values, by C++ type ----------------------------------------------------------------

double readNumber(const toml::node &n, const std::string &path, const Ctx &c, std::string_view unit) {
  if (const auto *f = n.as_floating_point()) return f->get();
  if (const auto *i = n.as_integer()) return static_cast<double>(i->get());
  c.fail(path, n, fmt::format("expected a number ({}), got {}", unit, typeName(n)));
}

int64_t readInteger(const toml::node &n, const std::string &path, const Ctx &c, int64_t lo, int64_t hi) {
  const auto *i = n.as_integer();
  if (!i) c.fail(path, n, fmt::format("expected an integer, got {}", typeName(n)));
  if (i->get() < lo || i->get() > hi) c.fail(path, n, fmt::format("expected an integer in [{}, {}]", lo, hi));
  return i->get();
}

void readValue(double &out, const toml::node &n, const std::string &path, const Ctx &c, std::string_view unit) {
  out = readNumber(n, path, c, unit);
}
void readValue(int &out, const toml::node &n, const std::string &path, const Ctx &c, std::string_view) {
  out = static_cast<int>(readInteger(n, path, c, std::numeric_limits<int>::min(), std::numeric_limits<int>::max()));
}
template <class U>
  requires(std::is_unsigned_v<U> && !std::is_same_v<U, bool>)
void readValue(U &out, const toml::node &n, const std::string &path, const Ctx &c, std::string_view) {
  out = static_cast<U>(readInteger(n, path, c, 0, std::numeric_limits<int64_t>::max()));
}
void readValue(bool &out, const toml::node &n, const std::string &path, const Ctx &c, std::string_view) {
  const auto *b = n.as_boolean();
  if (!b) c.fail(path, n, fmt::format("expected true or false, got {}", typeName(n)));
  out = b->get();
}
void readValue(std::string &out, const toml::node &n, const std::string &path, const Ctx &c, std::string_view) {
  const auto *s = n.as_string();
  if (!s) c.fail(path, n, fmt::format("expected a string, got {}", typeName(n)));
  out = s->get();
}
template <class E>
  requires std::is_enum_v<E>
void readValue(E &out, const toml::node &n, const std::string &path, const Ctx &c, std::string_view) {
  const auto *s = n.as_string();
  if (!s) c.fail(path, n, fmt::format("expected a string, one of {}; got {}", enumChoices<E>(), typeName(n)));
  std::vector<std::string> names;
  for (const auto &e : enumNames(E{})) {
    if (e.name == s->get()) { out = e.value; return; }
    names.emplace_back(e.name);
  }
  std::string hint = nearest(s->get(), names);
  c.fail(path, n, fmt::format("must be one of {}{}", enumChoices<E>(),
                              hint.empty() ? "" : fmt::format("; did you mean \"{}\"?", hint)));
}
void readValue(std::vector<double> &out, const toml::node &n, const std::string &path, const Ctx &c,
               std::string_view unit) {
  const auto *a = n.as_array();
  if (!a) c.fail(path, n, fmt::format("expected an array of numbers ({}), got {}", unit, typeName(n)));
  out.clear();
  for (std::size_t k = 0; k < a->size(); ++k) {
    const std::string p = fmt::format("{}[{}]", path, k);
    out.push_back(readNumber(*a->get(k), p, c, unit));
    c.record(p, *a->get(k));
  }
}
void readValue(std::vector<GrainInit> &out, const toml::node &n, const std::string &path, const Ctx &c,
               std::string_view) {
  static constexpr const char *kShape = "an array of inline tables {x = m, y = m, d = m, vx = m/s, vy = m/s, label = int}";
  const auto *a = n.as_array();
  if (!a) c.fail(path, n, fmt::format("expected {}, got {}", kShape, typeName(n)));
  out.clear();
  for (std::size_t k = 0; k < a->size(); ++k) {
    const std::string p = fmt::format("{}[{}]", path, k);
    const auto *t = a->get(k)->as_table();
    if (!t) c.fail(p, *a->get(k), fmt::format("expected an inline table {{x, y, d, vx, vy, label}}, got {}", typeName(*a->get(k))));
    GrainInit g;
    for (auto &&[key, v] : *t) {
      const std::string pk = p + "." + std::string(key.str());
      if (key.str() == "x") g.x = readNumber(v, pk, c, "m");
      else if (key.str() == "y") g.y = readNumber(v, pk, c, "m");
      else if (key.str() == "d") g.d = readNumber(v, pk, c, "m");
      else if (key.str() == "vx") g.vx = readNumber(v, pk, c, "m/s");
      else if (key.str() == "vy") g.vy = readNumber(v, pk, c, "m/s");
      else if (key.str() == "label") g.label = static_cast<int32_t>(readInteger(v, pk, c, INT32_MIN, INT32_MAX));
      else {
        static const std::vector<std::string> keys{"x", "y", "d", "vx", "vy", "label"};
        std::string hint = nearest(key.str(), keys);
        c.fail(pk, v, fmt::format("unknown key in a grain; allowed x, y, d (m), vx, vy (m/s), label{}",
                                  hint.empty() ? "" : fmt::format("; did you mean `{}.{}`?", p, hint)));
      }
      c.record(pk, v);
    }
    for (const char *req : {"x", "y", "d"})
      if (!t->contains(req))
        c.fail(p, *t, fmt::format("grain {} has no `{}`; x, y and d (m) are required", k, req));
    c.record(p, *t);
    out.push_back(g);
  }
}

// ---- the field table ----------------------------------------------------------------------------

struct Field {
  std::string section;  // "" = top level
  std::string key;
  std::string unit;
  std::function<void(Scene &, const toml::node &, const std::string &, const Ctx &)> read;
  std::function<std::string(const Scene &)> write;
  bool wants_string = false;  // string or enum: a --set value is taken as text whatever it parses as
  std::string path() const { return section.empty() ? key : section + "." + key; }
};

template <class Sec, class T>
Field field(std::string section, std::string key, Sec Scene::*sec, T Sec::*mem, std::string unit = "-") {
  Field f{std::move(section), std::move(key), unit, {}, {}};
  f.read = [sec, mem, unit](Scene &s, const toml::node &n, const std::string &path, const Ctx &c) {
    readValue(s.*sec.*mem, n, path, c, unit);
  };
  f.write = [sec, mem](const Scene &s) { return toText(s.*sec.*mem); };
  f.wants_string = std::is_same_v<T, std::string> || std::is_enum_v<T>;
  return f;
}

template <class T>
Field topField(std::string key, T Scene::*mem) {
  Field f{"", std::move(key), "-", {}, {}};
  f.read = [mem](Scene &s, const toml::node &n, const std::string &path, const Ctx &c) { readValue(s.*mem, n, path, c, "-"); };
  f.write = [mem](const Scene &s) { return toText(s.*mem); };
  f.wants_string = std::is_same_v<T, std::string>;
  return f;
}

// Every field of Scene, in the order sceneToToml writes them. Keys are the field names of scene.hpp.
const std::vector<Field> &fields() {
  using S = Scene;
  static const std::vector<Field> table = {
      topField("name", &S::name),
      topField("description", &S::description),
      field("cell", "width", &S::cell, &CellBox::width, "m"),
      field("cell", "height", &S::cell, &CellBox::height, "m"),
      field("grains", "source", &S::grains, &GrainSettings::source),
      field("grains", "count", &S::grains, &GrainSettings::count),
      field("grains", "d_min", &S::grains, &GrainSettings::d_min, "m"),
      field("grains", "d_max", &S::grains, &GrainSettings::d_max, "m"),
      field("grains", "density", &S::grains, &GrainSettings::density, "kg/m^3"),
      field("grains", "seed", &S::grains, &GrainSettings::seed),
      field("grains", "overlap_tolerance", &S::grains, &GrainSettings::overlap_tolerance),
      field("grains", "overlap_removal", &S::grains, &GrainSettings::overlap_removal, "d"),
      field("grains", "lattice_spacing", &S::grains, &GrainSettings::lattice_spacing),
      field("grains", "packing_file", &S::grains, &GrainSettings::packing_file),
      field("grains", "transform", &S::grains, &GrainSettings::transform),
      field("grains", "packing_tiles", &S::grains, &GrainSettings::packing_tiles),
      field("grains", "trim_depth", &S::grains, &GrainSettings::trim_depth, "m"),
      field("grains", "remove_above", &S::grains, &GrainSettings::remove_above, "m"),
      field("grains", "band_height", &S::grains, &GrainSettings::band_height, "m"),
      field("grains", "perturbation", &S::grains, &GrainSettings::perturbation, "d"),
      field("grains", "perturbation_seed", &S::grains, &GrainSettings::perturbation_seed),
      field("grains", "packing_seed", &S::grains, &GrainSettings::packing_seed),
      field("grains", "list", &S::grains, &GrainSettings::list),
      field("rain", "batch", &S::rain, &RainSettings::batch),
      field("rain", "interval", &S::rain, &RainSettings::interval, "s"),
      field("rain", "release_band", &S::rain, &RainSettings::release_band, "m"),
      field("rain", "speed", &S::rain, &RainSettings::speed, "m/s"),
      field("rain", "rest_speed", &S::rain, &RainSettings::rest_speed, "m/s"),
      field("rain", "max_time", &S::rain, &RainSettings::max_time, "s"),
      field("gravity", "enabled", &S::gravity, &GravitySettings::enabled),
      field("gravity", "g", &S::gravity, &GravitySettings::g, "m/s^2"),
      field("walls", "enabled", &S::walls, &WallSettings::enabled),
      field("contacts", "enabled", &S::contacts, &ContactSettings::enabled),
      field("contacts", "restitution", &S::contacts, &ContactSettings::restitution),
      field("contacts", "tolerance", &S::contacts, &ContactSettings::tolerance),
      field("contacts", "stop_rule", &S::contacts, &ContactSettings::stop_rule),
      field("contacts", "error_tolerance", &S::contacts, &ContactSettings::error_tolerance),
      field("contacts", "max_sweeps", &S::contacts, &ContactSettings::max_sweeps),
      field("contacts", "solver", &S::contacts, &ContactSettings::solver),
      field("contacts", "relaxation", &S::contacts, &ContactSettings::relaxation),
      field("contacts", "adaptive_relaxation", &S::contacts, &ContactSettings::adaptive_relaxation),
      field("contacts", "active_set", &S::contacts, &ContactSettings::active_set),
      field("contacts", "margin", &S::contacts, &ContactSettings::margin),
      field("contacts", "predictive", &S::contacts, &ContactSettings::predictive),
      field("contacts", "activation_gamma", &S::contacts, &ContactSettings::activation_gamma),
      field("contacts", "overlap_correction", &S::contacts, &ContactSettings::overlap_correction),
      field("contacts", "reorder_interval", &S::contacts, &ContactSettings::reorder_interval),
      field("contacts", "max_colours", &S::contacts, &ContactSettings::max_colours),
      field("contacts", "bands", &S::contacts, &ContactSettings::bands),
      field("contacts", "stop_on_cap", &S::contacts, &ContactSettings::stop_on_cap),
      field("gas", "enabled", &S::gas, &GasSettings::enabled),
      field("gas", "nodes_across", &S::gas, &GasSettings::nodes_across),
      field("gas", "viscosity", &S::gas, &GasSettings::viscosity, "Pa s"),
      field("gas", "p0", &S::gas, &GasSettings::p0, "Pa"),
      field("gas", "rho2_min", &S::gas, &GasSettings::rho2_min),
      field("gas", "cutoff_basis", &S::gas, &GasSettings::cutoff_basis),
      field("gas", "rho_max", &S::gas, &GasSettings::rho_max),
      field("gas", "cutoff_in_capacity", &S::gas, &GasSettings::cutoff_in_capacity),
      field("gas", "diameter_basis", &S::gas, &GasSettings::diameter_basis),
      field("gas", "velocity_average", &S::gas, &GasSettings::velocity_average),
      field("gas", "solver", &S::gas, &GasSettings::solver),
      field("gas", "supernodal", &S::gas, &GasSettings::supernodal),
      field("gas", "parallel_solve", &S::gas, &GasSettings::parallel_solve),
      field("gas", "tolerance", &S::gas, &GasSettings::tolerance),
      field("gas", "max_iterations", &S::gas, &GasSettings::max_iterations),
      field("gas", "lag", &S::gas, &GasSettings::lag),
      field("gas", "refresh_iterations", &S::gas, &GasSettings::refresh_iterations),
      field("gas", "guess_order", &S::gas, &GasSettings::guess_order),
      field("gas", "theta", &S::gas, &GasSettings::theta),
      field("gas", "scheme", &S::gas, &GasSettings::scheme),
      field("gas", "form", &S::gas, &GasSettings::form),
      field("gas", "linearised", &S::gas, &GasSettings::linearised),
      field("gas", "open_left", &S::gas, &GasSettings::open_left),
      field("gas", "open_right", &S::gas, &GasSettings::open_right),
      field("gas", "open_bottom", &S::gas, &GasSettings::open_bottom),
      field("gas", "open_top", &S::gas, &GasSettings::open_top),
      field("gas", "stop_on_failure", &S::gas, &GasSettings::stop_on_failure),
      field("time", "h", &S::time, &TimeSettings::h, "s"),
      field("time", "end", &S::time, &TimeSettings::end, "s"),
      field("output", "series_interval", &S::output, &OutputSettings::series_interval, "s"),
      field("output", "snapshot_interval", &S::output, &OutputSettings::snapshot_interval, "s"),
      field("output", "snapshot_times", &S::output, &OutputSettings::snapshot_times, "s"),
      field("output", "frame_interval", &S::output, &OutputSettings::frame_interval, "s"),
      field("output", "frame_width", &S::output, &OutputSettings::frame_width),
      field("output", "colour_by", &S::output, &OutputSettings::colour_by),
      field("output", "checkpoint_interval", &S::output, &OutputSettings::checkpoint_interval, "s"),
      field("output", "progress_interval", &S::output, &OutputSettings::progress_interval, "s"),
  };
  return table;
}

const std::vector<std::string> &sectionNames() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const Field &f : fields())
      if (!f.section.empty() && std::find(v.begin(), v.end(), f.section) == v.end()) v.push_back(f.section);
    return v;
  }();
  return names;
}

bool isSection(std::string_view s) {
  const auto &n = sectionNames();
  return std::find(n.begin(), n.end(), s) != n.end();
}

const Field *findField(std::string_view section, std::string_view key) {
  for (const Field &f : fields())
    if (f.section == section && f.key == key) return &f;
  return nullptr;
}

// "unknown key; did you mean `contacts.restitution`?" over all known keys (a typo in the key, or the
// right key in the wrong section), else the keys of that section.
std::string unknownKeyAdvice(std::string_view section, std::string_view key) {
  const std::string full = section.empty() ? std::string(key) : fmt::format("{}.{}", section, key);
  std::string best;
  std::size_t best_d = std::numeric_limits<std::size_t>::max();
  auto consider = [&](const std::string &cand, std::size_t d) {
    if (d < best_d) { best_d = d; best = cand; }
  };
  for (const Field &f : fields()) {
    consider(f.path(), editDistance(full, f.path()));
    consider(f.path(), editDistance(key, f.key) + (f.section == section ? 0 : 2));
  }
  if (section.empty())
    for (const std::string &s : sectionNames()) consider("[" + s + "]", editDistance(key, s));
  if (best_d <= std::max<std::size_t>(2, key.size() / 3))
    return fmt::format("unknown key; did you mean `{}`?", best);
  std::string known;
  for (const Field &f : fields())
    if (f.section == section) known += (known.empty() ? "" : ", ") + f.key;
  if (!isSection(section)) {
    known.clear();
    for (const std::string &s : sectionNames()) known += (known.empty() ? "[" : ", [") + s + "]";
    return fmt::format("unknown key; the scene has name, description and the sections {}", known);
  }
  return fmt::format("unknown key; [{}] has {}", section, known);
}

[[noreturn]] void unknownKey(const Ctx &c, std::string_view section, std::string_view key, const toml::node &n,
                             const toml::key &k) {
  const std::string full = section.empty() ? std::string(key) : fmt::format("{}.{}", section, key);
  Loc l = c.at(n);
  if (c.positions) { l.line = static_cast<int>(k.source().begin.line); l.column = static_cast<int>(k.source().begin.column); }
  throw SceneError(full, valueText(n), unknownKeyAdvice(section, key), l.origin, l.line, l.column);
}

void readField(Scene &s, const Field &f, const toml::node &n, const Ctx &c) {
  f.read(s, n, f.path(), c);
  c.record(f.path(), n);
}

void readDocument(Scene &s, const toml::table &root, const Ctx &c) {
  for (auto &&[k, node] : root) {
    const std::string_view key = k.str();
    if (const Field *f = findField("", key)) { readField(s, *f, node, c); continue; }
    if (!isSection(key)) unknownKey(c, "", key, node, k);
    const toml::table *t = node.as_table();
    if (!t) c.fail(std::string(key), node, fmt::format("expected a table [{}], got {}", key, typeName(node)));
    for (auto &&[k2, n2] : *t) {
      const Field *f = findField(key, k2.str());
      if (!f) unknownKey(c, key, k2.str(), n2, k2);
      readField(s, *f, n2, c);
    }
  }
}

// --set section.key=value: the value is TOML ("0.8", "true", "[0.1, 0.2]", "\"x\"") or, when it does
// not parse as one, a bare string ("umfpack").
void applyOverride(Scene &s, const std::string &text, std::map<std::string, Loc> &where) {
  const std::string origin = "--set " + text;
  const std::size_t eq = text.find('=');
  auto trim = [](std::string v) {
    const auto b = v.find_first_not_of(" \t"), e = v.find_last_not_of(" \t");
    return b == std::string::npos ? std::string{} : v.substr(b, e - b + 1);
  };
  if (eq == std::string::npos)
    throw SceneError("--set", text, "expected section.key=value, e.g. --set contacts.restitution=0.8", origin);
  const std::string path = trim(text.substr(0, eq)), value = trim(text.substr(eq + 1));
  const std::size_t dot = path.find('.');
  const std::string section = dot == std::string::npos ? "" : path.substr(0, dot);
  const std::string key = dot == std::string::npos ? path : path.substr(dot + 1);
  const Field *f = findField(section, key);
  if (!f) {
    if (section.empty() && isSection(key))
      throw SceneError(path, value, fmt::format("[{}] is a section; set one of its keys: --set {}.KEY=value", key, key), origin);
    throw SceneError(path, value, unknownKeyAdvice(section, key), origin);
  }
  toml::table doc;
  try {
    doc = toml::parse("v = " + value);
    // Not one plain value ("1\nw = 2"), or a string field given something else (name=2d, name=inf):
    // the text itself.
    if (doc.size() != 1 || !doc.contains("v") || (f->wants_string && !doc.get("v")->is_string()))
      doc = toml::table{{"v", value}};
  } catch (const toml::parse_error &) {
    doc = toml::table{{"v", value}};
  }
  readField(s, *f, *doc.get("v"), Ctx{origin, false, &where});
}

// "@NAME" must name a built-in scene: the packing it makes is what the scene loads.
void checkPackingName(const Scene &s) {
  const std::string &file = s.grains.packing_file;
  if (s.grains.source != GrainSource::Packing || file.empty() || file.front() != '@') return;
  if (!builtinSceneText(file.substr(1)).empty()) return;
  std::string list;
  for (const auto &[n, d] : builtinScenes()) list += (list.empty() ? "" : ", ") + n;
  throw SceneError("grains.packing_file", "\"" + file + "\"",
                   fmt::format("\"@NAME\" must name a built-in packing scene; built-in scenes: {}", list));
}

// Runs validateScene and points its error at the line (or --set) that gave the field its value.
void validateWithOrigin(const Scene &s, const std::string &origin, const std::map<std::string, Loc> &where) {
  try {
    validateScene(s);
    checkPackingName(s);
  } catch (const SceneError &e) {
    if (!e.origin.empty()) throw;
    Loc l{origin};
    auto it = where.find(e.field);
    if (it == where.end()) {
      // "grains.list[3] and grains.list[5]" or "x.y[2].z": try the leading path.
      const std::string head = e.field.substr(0, e.field.find(' '));
      it = where.find(head);
    }
    if (it != where.end()) l = it->second;
    throw SceneError(e.field, e.value, e.allowed, l.origin, l.line, l.column);
  }
}

}  // namespace

namespace {
// Reads `toml_text` over the settings already in `s` (the defaults, or a file's stem as its name).
Scene parseOver(Scene s, std::string_view toml_text, const std::string &origin,
                const std::vector<std::string> &overrides) {
  toml::table root;
  try {
    root = toml::parse(toml_text, origin);
  } catch (const toml::parse_error &e) {
    throw SceneError("", "", fmt::format("TOML syntax error: {}", e.description()), origin,
                     static_cast<int>(e.source().begin.line), static_cast<int>(e.source().begin.column));
  }
  std::map<std::string, Loc> where;
  readDocument(s, root, Ctx{origin, true, &where});
  for (const std::string &o : overrides) applyOverride(s, o, where);
  validateWithOrigin(s, origin, where);
  return s;
}
}  // namespace

Scene parseScene(std::string_view toml_text, const std::string &origin, const std::vector<std::string> &overrides) {
  return parseOver(Scene{}, toml_text, origin, overrides);
}

Scene loadScene(const std::string &name_or_path, const std::vector<std::string> &overrides) {
  const bool looks_like_path = name_or_path.find('/') != std::string::npos || name_or_path.ends_with(".toml");
  if (!looks_like_path) {
    const std::string_view text = builtinSceneText(name_or_path);
    if (!text.empty()) return parseScene(text, "built-in scene " + name_or_path, overrides);
  }
  std::ifstream in(name_or_path, std::ios::binary);
  if (!in) {
    std::vector<std::string> names;
    std::string list;
    for (const auto &[n, d] : builtinScenes()) { names.push_back(n); list += (list.empty() ? "" : ", ") + n; }
    const std::string hint = looks_like_path ? std::string{} : nearest(name_or_path, names);
    throw SceneError("scene", name_or_path,
                     fmt::format("no such file and no built-in scene of that name{}; built-in scenes: {}",
                                 hint.empty() ? "" : fmt::format(" (did you mean `{}`?)", hint), list));
  }
  std::ostringstream text;
  text << in.rdbuf();
  // A file without a `name` takes its stem, so that outputs and packing caches get a useful name.
  Scene base;
  std::string stem = name_or_path.substr(name_or_path.find_last_of('/') + 1);
  if (stem.ends_with(".toml")) stem.resize(stem.size() - 5);
  if (!stem.empty()) base.name = stem;
  return parseOver(std::move(base), text.str(), name_or_path, overrides);
}

std::string sceneToToml(const Scene &s) {
  std::string out = "# gasgrain scene, every field written (reference: docs/SCENE.md)\n";
  std::string section;
  for (const Field &f : fields()) {
    if (f.section != section) {
      section = f.section;
      out += fmt::format("\n[{}]\n", section);
    }
    out += fmt::format("{} = {}\n", f.key, f.write(s));
  }
  return out;
}

std::vector<std::pair<std::string, std::string>> builtinScenes() {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto &[name, text] : detail::embeddedScenes()) {
    std::string description;
    try {
      description = toml::parse(text)["description"].value_or(std::string{});
    } catch (const toml::parse_error &e) {
      description = fmt::format("(does not parse: {})", e.description());
    }
    out.emplace_back(std::string(name), std::move(description));
  }
  return out;
}

std::string_view builtinSceneText(std::string_view name) {
  for (const auto &[n, text] : detail::embeddedScenes())
    if (n == name) return text;
  return {};
}

}  // namespace gg
