// Checks every numeric option of limoe_train gets, whatever its subcommand (docs/reliability.md
// section 2): CLI11 2.1 converts "99999999999999999999" to INT64_MAX and "-1" to UINT64_MAX without a
// word, and lets "nan" through its range checks. Not for: per-option ranges (each command adds its
// own CLI::Range next to the option).
#pragma once

#include <CLI/CLI.hpp>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <string>

namespace limoe::tools {

// Integers in base 10 (leading zeros dropped, so "010" is ten, not CLI11's octal eight), no
// overflow of 64 bits, no sign for unsigned options; the option's own range check comes after.
inline CLI::Validator strict_integer(bool is_unsigned) {
  return CLI::Validator(
      [is_unsigned](std::string& s) -> std::string {
        size_t i = (!s.empty() && (s[0] == '-' || s[0] == '+')) ? 1 : 0;
        if (i == s.size()) return "expected an integer, got '" + s + "'";
        for (size_t k = i; k < s.size(); ++k)
          if (s[k] < '0' || s[k] > '9') return "expected an integer, got '" + s + "'";
        if (is_unsigned && s[0] == '-') return "expected a non-negative integer, got '" + s + "'";
        errno = 0;
        if (is_unsigned) (void)std::strtoull(s.c_str(), nullptr, 10);
        else (void)std::strtoll(s.c_str(), nullptr, 10);
        if (errno == ERANGE) return "the integer " + s + " does not fit in 64 bits";
        // Drop leading zeros (CLI11 reads a leading 0 as octal).
        const std::string sign = i ? s.substr(0, 1) : "";
        size_t first = i;
        while (first + 1 < s.size() && s[first] == '0') ++first;
        s = sign + s.substr(first);
        return "";
      },
      "", is_unsigned ? "UNSIGNED_INTEGER" : "INTEGER");
}

inline CLI::Validator finite_number() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        char* end = nullptr;
        errno = 0;
        const double v = std::strtod(s.c_str(), &end);
        if (s.empty() || end != s.c_str() + s.size()) return "expected a number, got '" + s + "'";
        if (!std::isfinite(v) || errno == ERANGE) return "expected a finite number, got '" + s + "'";
        return "";
      },
      "", "FINITE");
}

// Adds strict_integer / finite_number to every INT, UINT and FLOAT option of `app` and of every
// subcommand below it. Call after all options are registered.
inline void add_numeric_checks(CLI::App& app) {
  for (CLI::Option* opt : app.get_options()) {
    const std::string type = opt->get_type_name();
    if (type.rfind("UINT", 0) == 0) opt->check(strict_integer(true));
    else if (type.rfind("INT", 0) == 0) opt->check(strict_integer(false));
    else if (type.rfind("FLOAT", 0) == 0) opt->check(finite_number());
  }
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) add_numeric_checks(*sub);
}

}  // namespace limoe::tools
