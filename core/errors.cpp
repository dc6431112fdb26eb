#include "core/errors.hpp"

namespace gg {

SceneError::SceneError(std::string f, std::string v, std::string a, std::string o, int l, int c)
    : std::runtime_error(message(f, v, a, o, l, c)), field(std::move(f)), value(std::move(v)), allowed(std::move(a)),
      origin(std::move(o)), line(l), column(c) {}

// Built by append() into one string: GCC 12 -O3 reports a false -Wrestrict on the chain of
// operator+ temporaries this used to be.
std::string SceneError::message(const std::string &f, const std::string &v, const std::string &a, const std::string &o,
                                int l, int c) {
  std::string m = o;
  if (!o.empty() && l > 0) m.append(":").append(std::to_string(l)).append(":").append(std::to_string(c));
  if (!m.empty()) m.append(": ");
  if (!f.empty()) m.append(f).append(" = ").append(v).append(": ");
  return m.append(a);
}

}  // namespace gg
