// What a generated test volume is (generators.h samples it): plain data, apart from the analytic
// fields, so that scene descriptions can hold it.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include "isospline/core/names.h"

namespace isospline {

struct GeneratorOptions {
  std::string kind = "marschner-lobb";  // marschner-lobb | sphere | torus
  int64_t size = 64;                    // samples per axis
  double alpha = 0.25, fM = 6.0;        // Marschner-Lobb
  double radius = 0.6;                  // sphere
  double ring = 0.55, tube = 0.25;      // torus
  double noise = 0.0;                   // Gaussian sigma added to every sample
  uint64_t seed = 1;

  bool operator==(const GeneratorOptions&) const = default;
};

// The generator kinds, for GeneratorOptions::kind (their own names as values).
inline constexpr std::array<NamedValue<std::string_view>, 3> kGeneratorKinds{{
    {"marschner-lobb", "marschner-lobb"},
    {"sphere", "sphere"},
    {"torus", "torus"},
}};

}  // namespace isospline
