#include "io/json.hpp"

#include <fmt/format.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace gg {

namespace {

struct Parser {
  std::string_view s;
  const std::string &origin;
  std::size_t i = 0;

  [[noreturn]] void fail(const std::string &what) const {
    throw std::runtime_error(fmt::format("{}: offset {}: {}", origin, i, what));
  }
  void ws() {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\n' || s[i] == '\r' || s[i] == '\t')) ++i;
  }
  bool literal(std::string_view word) {
    if (s.substr(i, word.size()) != word) return false;
    i += word.size();
    return true;
  }
  static void appendUtf8(std::string &out, unsigned cp) {
    if (cp < 0x80) {
      out += static_cast<char>(cp);
    } else if (cp < 0x800) {
      out += static_cast<char>(0xC0 | (cp >> 6));
      out += static_cast<char>(0x80 | (cp & 0x3F));
    } else {
      out += static_cast<char>(0xE0 | (cp >> 12));
      out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
      out += static_cast<char>(0x80 | (cp & 0x3F));
    }
  }
  std::string str() {
    if (i >= s.size() || s[i] != '"') fail("expected a string");
    ++i;
    std::string out;
    while (true) {
      if (i >= s.size()) fail("unterminated string");
      const char c = s[i++];
      if (c == '"') return out;
      if (c != '\\') { out += c; continue; }
      if (i >= s.size()) fail("unterminated escape");
      const char e = s[i++];
      switch (e) {
        case '"': out += '"'; break;
        case '\\': out += '\\'; break;
        case '/': out += '/'; break;
        case 'b': out += '\b'; break;
        case 'f': out += '\f'; break;
        case 'n': out += '\n'; break;
        case 'r': out += '\r'; break;
        case 't': out += '\t'; break;
        case 'u': {
          if (i + 4 > s.size()) fail("short \\u escape");
          appendUtf8(out, static_cast<unsigned>(std::strtoul(std::string(s.substr(i, 4)).c_str(), nullptr, 16)));
          i += 4;
          break;
        }
        default: fail(fmt::format("bad escape \\{}", e));
      }
    }
  }
  Json value() {
    ws();
    if (i >= s.size()) fail("unexpected end");
    const char c = s[i];
    if (c == '{') {
      ++i;
      Json obj = Json::object();
      ws();
      if (i < s.size() && s[i] == '}') { ++i; return obj; }
      while (true) {
        ws();
        std::string key = str();
        ws();
        if (i >= s.size() || s[i] != ':') fail("expected ':'");
        ++i;
        obj.set(std::move(key), value());
        ws();
        if (i < s.size() && s[i] == ',') { ++i; continue; }
        if (i < s.size() && s[i] == '}') { ++i; return obj; }
        fail("expected ',' or '}'");
      }
    }
    if (c == '[') {
      ++i;
      Json arr = Json::array();
      ws();
      if (i < s.size() && s[i] == ']') { ++i; return arr; }
      while (true) {
        arr.push(value());
        ws();
        if (i < s.size() && s[i] == ',') { ++i; continue; }
        if (i < s.size() && s[i] == ']') { ++i; return arr; }
        fail("expected ',' or ']'");
      }
    }
    if (c == '"') return Json(str());
    if (literal("true")) return Json(true);
    if (literal("false")) return Json(false);
    if (literal("null")) return Json();
    // Numbers; NaN / Infinity as some writers spell them are read as numbers too.
    if (literal("NaN") || literal("nan")) return Json(std::numeric_limits<double>::quiet_NaN());
    const std::string rest(s.substr(i, std::min<std::size_t>(64, s.size() - i)));
    char *end = nullptr;
    const double x = std::strtod(rest.c_str(), &end);
    if (end == rest.c_str()) fail("expected a value");
    i += static_cast<std::size_t>(end - rest.c_str());
    return Json(x);
  }
};

void escapeTo(std::string &out, const std::string &s) {
  out += '"';
  for (const char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) out += fmt::format("\\u{:04x}", static_cast<unsigned>(c));
        else out += c;
    }
  }
  out += '"';
}

}  // namespace

Json Json::parse(std::string_view text, const std::string &origin) {
  Parser p{text, origin};
  Json v = p.value();
  p.ws();
  if (p.i != text.size()) p.fail("trailing characters after the value");
  return v;
}

const Json *Json::find(std::string_view key) const {
  if (type_ != Type::Object) return nullptr;
  for (const auto &[k, v] : fields_)
    if (k == key) return &v;
  return nullptr;
}

const Json *Json::at(std::string_view path) const {
  const Json *j = this;
  while (j && !path.empty()) {
    const std::size_t dot = path.find('.');
    j = j->find(path.substr(0, dot));
    path = dot == std::string_view::npos ? std::string_view() : path.substr(dot + 1);
  }
  return j;
}

Json &Json::set(std::string key, Json value) {
  type_ = Type::Object;
  for (auto &[k, v] : fields_)
    if (k == key) { v = std::move(value); return *this; }
  fields_.emplace_back(std::move(key), std::move(value));
  return *this;
}

Json &Json::push(Json value) {
  type_ = Type::Array;
  items_.push_back(std::move(value));
  return *this;
}

std::string Json::dump(int indent) const {
  std::string out;
  dumpTo(out, indent, 0);
  if (indent > 0) out += '\n';
  return out;
}

void Json::dumpTo(std::string &out, int indent, int level) const {
  const auto newline = [&](int l) {
    if (indent <= 0) return;
    out += '\n';
    out.append(static_cast<std::size_t>(indent * l), ' ');
  };
  switch (type_) {
    case Type::Null: out += "null"; return;
    case Type::Bool: out += bool_ ? "true" : "false"; return;
    case Type::Number: out += std::isfinite(num_) ? fmt::format("{}", num_) : "null"; return;
    case Type::String: escapeTo(out, str_); return;
    case Type::Array: {
      // Arrays of plain values on one line; arrays of objects one item per line.
      bool flat = true;
      for (const Json &j : items_) flat = flat && j.type_ != Type::Object && j.type_ != Type::Array;
      out += '[';
      for (std::size_t k = 0; k < items_.size(); ++k) {
        if (k) out += flat ? ", " : ",";
        if (!flat) newline(level + 1);
        items_[k].dumpTo(out, indent, level + 1);
      }
      if (!flat && !items_.empty()) newline(level);
      out += ']';
      return;
    }
    case Type::Object: {
      out += '{';
      for (std::size_t k = 0; k < fields_.size(); ++k) {
        if (k) out += ',';
        newline(level + 1);
        escapeTo(out, fields_[k].first);
        out += indent > 0 ? ": " : ":";
        fields_[k].second.dumpTo(out, indent, level + 1);
      }
      if (!fields_.empty()) newline(level);
      out += '}';
      return;
    }
  }
}

Json readJsonFile(const std::string &path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot be read", path));
  std::stringstream ss;
  ss << in.rdbuf();
  return Json::parse(ss.str(), path);
}

}  // namespace gg
