#pragma once
/// \file Typed, validated access to one TOML table (private to src/config: toml++ is a shared
/// library in Debian and is included only here). Every key read is recorded; finish() rejects
/// the keys nobody asked for, with the nearest valid name as a suggestion.
#include "px/core/error.hpp"
#include "px/core/vec.hpp"

#include <toml++/toml.h>

#include <cstdint>
#include <limits>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace px::config {

/// A closed or open numeric interval for validation; printed in error messages.
struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false, hi_open = false;
  static Range positive() { return {0.0, std::numeric_limits<double>::infinity(), true, false}; }
  static Range nonnegative() {
    return {0.0, std::numeric_limits<double>::infinity(), false, false};
  }
  static Range any() { return {}; }
  bool contains(double v) const;
  std::string text() const;
};

/// Edit distance, for "did you mean" suggestions.
std::size_t edit_distance(const std::string& a, const std::string& b);
/// The candidate nearest to `word`, or "" if none is close.
std::string nearest(const std::string& word, const std::vector<std::string>& candidates);

class Table {
public:
  /// `path` is the dotted name of the table ("contact.wall"); `file` the case file name.
  Table(const toml::table* t, std::string path, std::string file);

  bool has(const std::string& key) const;
  /// The key is present and holds an array.
  bool is_array(const std::string& key) const;
  /// The key is present and holds a string.
  bool is_string(const std::string& key) const;
  /// Elements of the array at `key` (0: absent or not an array).
  std::size_t array_size(const std::string& key) const;
  const std::string& path() const { return path_; }

  double real(const std::string& key, std::optional<double> def, Range r = Range::any());
  std::int64_t integer(const std::string& key, std::optional<std::int64_t> def,
                       Range r = Range::any());
  bool boolean(const std::string& key, std::optional<bool> def);
  std::string string(const std::string& key, std::optional<std::string> def);
  /// A string restricted to a list of names (an enum in the case file).
  std::string choice(const std::string& key, std::optional<std::string> def,
                     const std::vector<std::string>& allowed);
  /// An array of exactly three numbers.
  Vec3 vec3(const std::string& key, std::optional<Vec3> def, Range r = Range::any());
  std::vector<double> reals(const std::string& key, std::optional<std::vector<double>> def,
                            Range r = Range::any());
  std::vector<bool> booleans(const std::string& key, std::size_t n,
                             std::optional<std::vector<bool>> def);
  std::vector<std::int64_t> integers(const std::string& key, std::size_t n,
                                     std::optional<std::vector<std::int64_t>> def, Range r);
  std::vector<std::string> strings(const std::string& key);

  /// Sub-table (absent -> an empty table, so defaults apply).
  Table sub(const std::string& key);
  std::optional<Table> optional_sub(const std::string& key);
  /// Array of tables `[[key]]`; absent -> empty.
  std::vector<Table> array_of_tables(const std::string& key);

  /// Reject keys that were never read (call after reading everything).
  void finish() const;

  /// An error about `key` of this table, with file and line.
  [[noreturn]] void fail(const std::string& key, const std::string& what) const;
  std::string where(const std::string& key) const;
  /// A required key is absent (names a misspelt near miss if the table has one).
  [[noreturn]] void missing(const std::string& key, const std::string& what) const;

private:
  const toml::node* node(const std::string& key);
  const toml::table* t_;
  std::string path_, file_;
  std::set<std::string> seen_;
};

} // namespace px::config
