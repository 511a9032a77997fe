#include "reader.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>

namespace px::config {

bool Range::contains(double v) const {
  if (!std::isfinite(v)) return false;
  if (lo_open ? !(v > lo) : !(v >= lo)) return false;
  if (hi_open ? !(v < hi) : !(v <= hi)) return false;
  return true;
}

std::string Range::text() const {
  const bool has_lo = std::isfinite(lo), has_hi = std::isfinite(hi);
  if (has_lo && has_hi)
    return fmt::format("{}{}, {}{}", lo_open ? "(" : "[", lo, hi, hi_open ? ")" : "]");
  if (has_lo) return fmt::format("{} {}", lo_open ? ">" : ">=", lo);
  if (has_hi) return fmt::format("{} {}", hi_open ? "<" : "<=", hi);
  return "a finite number";
}

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j)
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] != b[j - 1])});
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

std::string nearest(const std::string& word, const std::vector<std::string>& candidates) {
  std::string best;
  std::size_t best_d = std::numeric_limits<std::size_t>::max();
  for (const auto& c : candidates) {
    const std::size_t d = edit_distance(word, c);
    if (d < best_d) best_d = d, best = c;
  }
  // Accept a suggestion only if it is reasonably close (a third of the word, at least 2 edits).
  if (best_d <= std::max<std::size_t>(2, word.size() / 3)) return best;
  return {};
}

Table::Table(const toml::table* t, std::string path, std::string file)
    : t_(t), path_(std::move(path)), file_(std::move(file)) {}

bool Table::has(const std::string& key) const {
  return t_ && t_->contains(key);
}

bool Table::is_array(const std::string& key) const {
  return t_ && t_->get(key) && t_->get(key)->is_array();
}

bool Table::is_string(const std::string& key) const {
  return t_ && t_->get(key) && t_->get(key)->is_string();
}

std::size_t Table::array_size(const std::string& key) const {
  return is_array(key) ? t_->get(key)->as_array()->size() : 0;
}

std::string Table::where(const std::string& key) const {
  std::string full = path_.empty() ? key : path_ + "." + key;
  if (t_) {
    if (const toml::node* n = t_->get(key); n && n->source().begin.line > 0)
      return fmt::format("{}:{}: {}", file_, n->source().begin.line, full);
    if (t_->source().begin.line > 0)
      return fmt::format("{}:{}: {}", file_, t_->source().begin.line, full);
  }
  return fmt::format("{}: {}", file_, full);
}

void Table::fail(const std::string& key, const std::string& what) const {
  throw InputError(fmt::format("{} {}", where(key), what));
}

void Table::missing(const std::string& key, const std::string& what) const {
  // A required key is absent: if an unknown key of this table is a near miss, name it.
  std::string hint;
  if (t_)
    for (const auto& [k, v] : *t_) {
      const std::string other(k.str());
      if (!seen_.count(other) && nearest(other, {key}) == key)
        hint = fmt::format("; found '{}' (did you mean '{}'?)", other, key);
    }
  fail(key, fmt::format("is required ({}){}", what, hint));
}

const toml::node* Table::node(const std::string& key) {
  seen_.insert(key);
  return t_ ? t_->get(key) : nullptr;
}

static std::string node_text(const toml::node& n) {
  std::string s;
  if (auto v = n.as_string()) return fmt::format("\"{}\"", v->get());
  if (auto v = n.as_integer()) return fmt::format("{}", v->get());
  if (auto v = n.as_floating_point()) return fmt::format("{}", v->get());
  if (auto v = n.as_boolean()) return v->get() ? "true" : "false";
  if (n.is_array()) return "an array";
  if (n.is_table()) return "a table";
  return "a value";
}

static std::optional<double> as_real(const toml::node& n) {
  // Integers are accepted where a real is expected (pitfalls.md: gravity = [0, 0, -9.81]).
  if (auto v = n.as_floating_point()) return v->get();
  if (auto v = n.as_integer()) return static_cast<double>(v->get());
  return std::nullopt;
}

double Table::real(const std::string& key, std::optional<double> def, Range r) {
  const toml::node* n = node(key);
  if (!n) {
    if (!def) missing(key, fmt::format("a number, {}", r.text()));
    return *def;
  }
  auto v = as_real(*n);
  if (!v) fail(key, fmt::format("= {} has the wrong type: expected a number", node_text(*n)));
  if (!r.contains(*v)) fail(key, fmt::format("= {} is out of range: allowed {}", *v, r.text()));
  return *v;
}

std::int64_t Table::integer(const std::string& key, std::optional<std::int64_t> def, Range r) {
  const toml::node* n = node(key);
  if (!n) {
    if (!def) missing(key, fmt::format("an integer, {}", r.text()));
    return *def;
  }
  auto v = n->as_integer();
  if (!v) fail(key, fmt::format("= {} has the wrong type: expected an integer", node_text(*n)));
  if (!r.contains(double(v->get())))
    fail(key, fmt::format("= {} is out of range: allowed {}", v->get(), r.text()));
  return v->get();
}

bool Table::boolean(const std::string& key, std::optional<bool> def) {
  const toml::node* n = node(key);
  if (!n) {
    if (!def) missing(key, "true or false");
    return *def;
  }
  auto v = n->as_boolean();
  if (!v) fail(key, fmt::format("= {} has the wrong type: expected true or false", node_text(*n)));
  return v->get();
}

std::string Table::string(const std::string& key, std::optional<std::string> def) {
  const toml::node* n = node(key);
  if (!n) {
    if (!def) missing(key, "a string");
    return *def;
  }
  auto v = n->as_string();
  if (!v) fail(key, fmt::format("= {} has the wrong type: expected a string", node_text(*n)));
  return v->get();
}

std::string Table::choice(const std::string& key, std::optional<std::string> def,
                          const std::vector<std::string>& allowed) {
  const std::string v = string(key, def);
  if (std::find(allowed.begin(), allowed.end(), v) == allowed.end()) {
    std::string list;
    for (const auto& a : allowed) list += (list.empty() ? "\"" : ", \"") + a + "\"";
    const std::string near = nearest(v, allowed);
    fail(key, fmt::format("= \"{}\" is not allowed: choose one of {}{}", v, list,
                          near.empty() ? "" : fmt::format(" (did you mean \"{}\"?)", near)));
  }
  return v;
}

std::vector<double> Table::reals(const std::string& key, std::optional<std::vector<double>> def,
                                 Range r) {
  const toml::node* n = node(key);
  if (!n) {
    if (!def) missing(key, "an array of numbers");
    return *def;
  }
  const toml::array* a = n->as_array();
  if (!a)
    fail(key, fmt::format("= {} has the wrong type: expected an array of numbers", node_text(*n)));
  std::vector<double> out;
  for (std::size_t i = 0; i < a->size(); ++i) {
    auto v = as_real(*a->get(i));
    if (!v) fail(key, fmt::format("element {} has the wrong type: expected a number", i));
    if (!r.contains(*v))
      fail(key, fmt::format("element {} = {} is out of range: allowed {}", i, *v, r.text()));
    out.push_back(*v);
  }
  return out;
}

Vec3 Table::vec3(const std::string& key, std::optional<Vec3> def, Range r) {
  if (!has(key)) {
    seen_.insert(key);
    if (!def) missing(key, "an array of three numbers");
    return *def;
  }
  auto v = reals(key, std::nullopt, r);
  if (v.size() != 3)
    fail(key, fmt::format("has {} elements: expected three numbers [x, y, z]", v.size()));
  return {v[0], v[1], v[2]};
}

std::vector<bool> Table::booleans(const std::string& key, std::size_t n,
                                  std::optional<std::vector<bool>> def) {
  const toml::node* nd = node(key);
  if (!nd) {
    if (!def) fail(key, "is required (an array of booleans)");
    return *def;
  }
  const toml::array* a = nd->as_array();
  if (!a || a->size() != n) fail(key, fmt::format("must be an array of {} booleans", n));
  std::vector<bool> out;
  for (std::size_t i = 0; i < n; ++i) {
    auto b = a->get(i)->as_boolean();
    if (!b) fail(key, fmt::format("element {} has the wrong type: expected true or false", i));
    out.push_back(b->get());
  }
  return out;
}

std::vector<std::int64_t> Table::integers(const std::string& key, std::size_t n,
                                          std::optional<std::vector<std::int64_t>> def, Range r) {
  const toml::node* nd = node(key);
  if (!nd) {
    if (!def) fail(key, "is required (an array of integers)");
    return *def;
  }
  const toml::array* a = nd->as_array();
  if (!a || a->size() != n) fail(key, fmt::format("must be an array of {} integers", n));
  std::vector<std::int64_t> out;
  for (std::size_t i = 0; i < n; ++i) {
    auto b = a->get(i)->as_integer();
    if (!b) fail(key, fmt::format("element {} has the wrong type: expected an integer", i));
    if (!r.contains(double(b->get())))
      fail(key, fmt::format("element {} = {} is out of range: allowed {}", i, b->get(), r.text()));
    out.push_back(b->get());
  }
  return out;
}

std::vector<std::string> Table::strings(const std::string& key) {
  const toml::node* nd = node(key);
  std::vector<std::string> out;
  if (!nd) return out;
  const toml::array* a = nd->as_array();
  if (!a) fail(key, "must be an array of strings");
  for (std::size_t i = 0; i < a->size(); ++i) {
    auto s = a->get(i)->as_string();
    if (!s) fail(key, fmt::format("element {} has the wrong type: expected a string", i));
    out.push_back(s->get());
  }
  return out;
}

Table Table::sub(const std::string& key) {
  const toml::node* n = node(key);
  const std::string p = path_.empty() ? key : path_ + "." + key;
  if (!n) return Table(nullptr, p, file_);
  if (!n->is_table()) fail(key, "must be a table ([" + p + "])");
  return Table(n->as_table(), p, file_);
}

std::optional<Table> Table::optional_sub(const std::string& key) {
  if (!has(key)) {
    seen_.insert(key);
    return std::nullopt;
  }
  return sub(key);
}

std::vector<Table> Table::array_of_tables(const std::string& key) {
  const toml::node* n = node(key);
  std::vector<Table> out;
  if (!n) return out;
  const std::string p = path_.empty() ? key : path_ + "." + key;
  const toml::array* a = n->as_array();
  if (!a || !a->is_array_of_tables())
    fail(key, fmt::format("must be an array of tables ([[{}]])", p));
  for (std::size_t i = 0; i < a->size(); ++i)
    out.emplace_back(a->get(i)->as_table(), fmt::format("{}[{}]", p, i), file_);
  return out;
}

void Table::finish() const {
  if (!t_) return;
  std::vector<std::string> known(seen_.begin(), seen_.end());
  for (const auto& [k, v] : *t_) {
    const std::string key(k.str());
    if (seen_.count(key)) continue;
    const std::string near = nearest(key, known);
    std::string list;
    for (const auto& a : known) list += (list.empty() ? "" : ", ") + a;
    fail(key, fmt::format("is not a known key{}; allowed keys here: {}",
                          near.empty() ? "" : fmt::format(" (did you mean '{}'?)", near),
                          list.empty() ? "(none)" : list));
  }
}

} // namespace px::config
