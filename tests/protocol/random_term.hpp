// A random term for the evaluation tests: every field uniform over its raw range (protocol.h).
#pragma once

#include <cstdint>  // uint8_t, int32_t, uint32_t
#include <random>   // std::mt19937_64, std::uniform_int_distribution

#include "pinarray/protocol.h"  // pa_msg, PA_FIELDS, PA_K_*

namespace testing_pa {

inline pa_msg random_term(uint8_t kind, std::mt19937_64& rng) {
  pa_msg m{};
  m.kind = kind;
  int i = 0;
#define PA_X_RAND(k, name, s, w, g, lo, hi, sc, u, doc)                           \
  if (kind == PA_K_##k) {                                                         \
    std::uniform_int_distribution<long long> d((long long)(lo), (long long)(hi)); \
    m.f[i++] = static_cast<int32_t>(static_cast<uint32_t>(d(rng)));               \
  }
  PA_FIELDS(PA_X_RAND)
#undef PA_X_RAND
  return m;
}

}  // namespace testing_pa
