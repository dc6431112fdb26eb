#pragma once
// A small JSON value for the project's own files (a study's study.json, run_summary.json, a stored
// state's sidecar) and for reading the analysis' summary.json: objects keep their key order, numbers
// are doubles, NaN and infinities are written as null (JSON has no other spelling for them) and read
// back as NaN.
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace gg {

class Json {
 public:
  enum class Type { Null, Bool, Number, String, Array, Object };

  Json() = default;
  Json(std::nullptr_t) {}
  Json(bool b) : type_(Type::Bool), bool_(b) {}
  Json(double x) : type_(Type::Number), num_(x) {}
  Json(int x) : Json(static_cast<double>(x)) {}
  Json(long x) : Json(static_cast<double>(x)) {}
  Json(long long x) : Json(static_cast<double>(x)) {}
  Json(unsigned long x) : Json(static_cast<double>(x)) {}
  Json(unsigned long long x) : Json(static_cast<double>(x)) {}
  Json(std::string s) : type_(Type::String), str_(std::move(s)) {}
  Json(const char *s) : Json(std::string(s)) {}
  static Json array() { Json j; j.type_ = Type::Array; return j; }
  static Json object() { Json j; j.type_ = Type::Object; return j; }

  // Throws std::runtime_error "ORIGIN: offset N: what" for text that is not one JSON value.
  static Json parse(std::string_view text, const std::string &origin);

  Type type() const { return type_; }
  bool isNull() const { return type_ == Type::Null; }
  // The value, or `fallback` when it is of another type.
  double number(double fallback = std::numeric_limits<double>::quiet_NaN()) const {
    return type_ == Type::Number ? num_ : fallback;
  }
  bool boolean(bool fallback = false) const { return type_ == Type::Bool ? bool_ : fallback; }
  const std::string &string() const { return str_; }  // empty unless a string
  const std::vector<Json> &items() const { return items_; }
  const std::vector<std::pair<std::string, Json>> &fields() const { return fields_; }

  // Object member `key` (nullptr when absent or not an object). at("a.b.c") follows dotted paths.
  const Json *find(std::string_view key) const;
  const Json *at(std::string_view dotted_path) const;
  double numberAt(std::string_view dotted_path) const {
    const Json *j = at(dotted_path);
    return j ? j->number() : std::numeric_limits<double>::quiet_NaN();
  }
  std::string stringAt(std::string_view dotted_path) const {
    const Json *j = at(dotted_path);
    return j ? j->string() : std::string();
  }

  // Builders: set() replaces an existing key; push() appends to an array.
  Json &set(std::string key, Json value);
  Json &push(Json value);

  // Pretty-printed with `indent` spaces per level (0: one line); numbers as the shortest decimal
  // that reads back to the same double.
  std::string dump(int indent = 2) const;

 private:
  void dumpTo(std::string &out, int indent, int level) const;

  Type type_ = Type::Null;
  bool bool_ = false;
  double num_ = 0;
  std::string str_;
  std::vector<Json> items_;
  std::vector<std::pair<std::string, Json>> fields_;
};

// Reads and parses a JSON file; throws std::runtime_error naming the file.
Json readJsonFile(const std::string &path);

}  // namespace gg
