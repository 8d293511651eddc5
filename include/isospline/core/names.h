// The one spelling of each enumerator (scene files, command line, logs) and the lookups every
// enumeration's table goes through: name of a value, value of a name, and the "must be one of"
// rule that scene keys and command-line options print for a name that is none of them.
//
// A table is any range of NamedValue<E> (a constexpr std::array in the option headers), listed
// in the order docs/scenes.md documents, which is the order the messages list the names in.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>

#include <fmt/format.h>

#include "isospline/core/error.h"

namespace isospline {

template <class E>
struct NamedValue {
  std::string_view name;
  E value;
};

// The value type of a table of NamedValue.
template <class Table>
using NamedValueType = std::decay_t<decltype(std::declval<const Table&>().begin()->value)>;

// The name of `value` ("?" when the table lacks it, which would be a bug in the table).
template <class Table>
std::string_view nameOf(const Table& table, const NamedValueType<Table>& value) {
  for (const auto& entry : table)
    if (entry.value == value) return entry.name;
  return "?";
}

// The value called `name`, if any.
template <class Table>
std::optional<NamedValueType<Table>> valueOf(const Table& table, std::string_view name) {
  for (const auto& entry : table)
    if (entry.name == name) return entry.value;
  return std::nullopt;
}

// "must be one of a, b, c".
template <class Table>
std::string choiceRule(const Table& table) {
  std::string rule = "must be one of ";
  bool first = true;
  for (const auto& entry : table) {
    if (!first) rule += ", ";
    rule += entry.name;
    first = false;
  }
  return rule;
}

// The value called `name`, or Error(what, "must be one of a, b, c (got 'name')").
template <class Table>
NamedValueType<Table> parseChoice(const Table& table, std::string_view name, const std::string& what) {
  if (auto value = valueOf(table, name)) return *value;
  throw Error(what, fmt::format("{} (got '{}')", choiceRule(table), name));
}

}  // namespace isospline
