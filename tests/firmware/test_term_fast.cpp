// The receive fast path (pa_eval_data, the AVR multiply/shift rewrites) is bit for bit the
// reference evaluation, and pa_core_handle's term shortcut is pa_decode + pa_core_apply.
#include <gtest/gtest.h>  // TEST, EXPECT_*

#include <cstdint>  // uint8_t, int32_t
#include <cstring>  // std::memcmp
#include <random>   // std::mt19937_64, std::uniform_int_distribution

#include "pinarray/module_core.h"  // pa_core, pa_core_handle, pa_core_apply
#include "pinarray/term_eval.h"    // pa_eval, pa_eval_data, pa_cos_q15, pa_gauss_q15
#include "term_eval_ref.h"         // pa_ref_eval, pa_ref_cos_q15, pa_ref_gauss_q15
#include "random_term.hpp"         // testing_pa::random_term
#include "term_tables.h"           // pa_cos_table, pa_gauss_table

namespace {

using testing_pa::random_term;

// Envelope codes near the modules (small widths, nearby centres) so the Gaussian paths run,
// not only their early "far away" exits.
void near_envelope(pa_msg& m, const pa_geom& g, std::mt19937_64& rng) {
  std::uniform_int_distribution<int> small(-40, 40);
  switch (m.kind) {
    case PA_K_T_GABOR1D:
      m.f[PA_T_GABOR1D_P] = static_cast<int32_t>(
          ((g.p_frac >> 16) + static_cast<uint32_t>(small(rng) * 97)) & 0xFFFFu);
      break;
    case PA_K_T_GABOR2D:
      m.f[PA_T_GABOR2D_PX] = std::max(0, std::min(511, 2 * g.x + small(rng) / 4));
      m.f[PA_T_GABOR2D_PY] = std::max(0, std::min(511, 2 * g.y + small(rng) / 4));
      break;
    case PA_K_T_RBF:
      m.f[PA_T_RBF_DX] = 64 * g.x + small(rng) * 8;
      m.f[PA_T_RBF_DY] = 64 * g.y + small(rng) * 8;
      m.f[PA_T_RBF_W] = static_cast<int32_t>(rng() % 4096u);
      break;
    default:
      break;
  }
}

TEST(TermFast, TablesStepByLessThan256SoInterpolationIs8x8) {
  for (int i = 0; i < (1 << PA_COS_BITS); ++i) {
    EXPECT_GE(pa_cos_table[i], pa_cos_table[i + 1]);
    EXPECT_LT(pa_cos_table[i] - pa_cos_table[i + 1], 256) << i;
  }
  for (int i = 0; i < (1 << PA_GAUSS_BITS); ++i) {
    EXPECT_GE(pa_gauss_table[i], pa_gauss_table[i + 1]);
    EXPECT_LT(pa_gauss_table[i] - pa_gauss_table[i + 1], 256) << i;
  }
}

TEST(TermFast, TurnsTableIsTheReferenceCosineAtEveryEighthBitPhase) {
  for (uint32_t t = 0; t < 256; ++t) EXPECT_EQ(pa_cos_turns_table[t], pa_ref_cos_q15(t << 24)) << t;
}

TEST(TermFast, Gabor2dScaleTableIsMantissaTimesPowerOfTwo) {
  for (unsigned w = 0; w < 256; ++w)
    EXPECT_EQ(pa_gabor2d_scale_table[w], (32u + (w & 31u)) << ((w >> 5) + 3u)) << w;
}

TEST(TermFast, PrimitivesEqualTheReferenceEverywhere) {
  // cos reads the phase's top 19 bits: all of them, with varying bits below.
  for (uint32_t top = 0; top < (1u << 19); ++top) {
    const uint32_t ph = (top << 13) | ((top * 2654435761u) & 0x1FFFu);
    ASSERT_EQ(pa_cos_q15(ph), pa_ref_cos_q15(ph)) << ph;
  }
  for (uint32_t x = 0; x < (5u << 16); ++x) ASSERT_EQ(pa_gauss_q15(x), pa_ref_gauss_q15(x)) << x;
}

TEST(TermFast, EveryFormEqualsTheReferenceAtRandomModules) {
  std::mt19937_64 rng(20261214);
  for (uint8_t kind = PA_K_T_DCT1D; kind <= PA_K_T_WAVE; ++kind) {
    long nonzero = 0;
    for (int geo = 0; geo < 400; ++geo) {
      const uint16_t cols = static_cast<uint16_t>(1 + rng() % 256);
      const uint16_t rows = static_cast<uint16_t>(1 + rng() % 256);
      pa_geom g;
      ASSERT_EQ(0, pa_geom_init(&g, static_cast<uint8_t>(rng() % cols),
                                static_cast<uint8_t>(rng() % rows), cols, rows));
      for (int t = 0; t < 500; ++t) {
        pa_msg m = random_term(kind, rng);
        if (t & 1) near_envelope(m, g, rng);
        const int32_t want = pa_ref_eval(&g, &m);
        ASSERT_EQ(pa_eval(&g, &m), want)
            << pa_kind_name(kind) << " at (" << int(g.x) << "," << int(g.y) << ") of " << cols
            << "x" << rows << " fields " << m.f[0] << " " << m.f[1] << " " << m.f[2] << " "
            << m.f[3] << " " << m.f[4] << " " << m.f[5] << " " << m.f[6];
        nonzero += want != 0;
      }
    }
    EXPECT_GT(nonzero, 400 * 500 / 10) << pa_kind_name(kind) << ": too few non-zero values";
  }
}

TEST(TermFast, DataPathEqualsDecodeThenEvalForRandomFrames) {
  std::mt19937_64 rng(7);
  pa_geom g;
  ASSERT_EQ(0, pa_geom_init(&g, 5, 10, 16, 16));
  long valid = 0, invalid = 0;
  for (int i = 0; i < 300000; ++i) {
    pa_frame fr{};
    // Mostly forms 0..7 (1..6 are terms), replace or not; a tenth any low bits.
    const uint64_t id = rng();
    fr.id = static_cast<uint16_t>(
        PA_ID(PA_FC_TERM, i % 10 == 0 ? (id & 0x7Fu) : ((id & 0x40u) | ((id >> 8) & 7u))));
    fr.dlc = 8;
    const uint64_t r = rng();
    for (int b = 0; b < 8; ++b) fr.data[b] = static_cast<uint8_t>(r >> (8 * b));
    if (i % 3 == 0) fr.data[4] = fr.data[5] = fr.data[6] = fr.data[7] = 0;  // valid DCT frames
    pa_msg m;
    const int st = pa_decode(&fr, &m);
    const int32_t v = pa_eval_data(&g, static_cast<uint8_t>(fr.id & 0x3Fu), fr.data);
    if (st == PA_OK) {
      ASSERT_EQ(v, pa_eval(&g, &m)) << std::hex << fr.id;
      ASSERT_EQ(v, pa_ref_eval(&g, &m)) << std::hex << fr.id;
      ++valid;
    } else {
      ASSERT_EQ(v, PA_EVAL_INVALID) << std::hex << fr.id << " status " << st;
      ++invalid;
    }
  }
  EXPECT_GT(valid, 100000);
  EXPECT_GT(invalid, 10000);
}

TEST(TermFast, CoreHandleShortcutEqualsDecodeAndApply) {
  std::mt19937_64 rng(11);
  pa_core fast, slow;
  pa_core_init(&fast, 1, 1);
  pa_core_init(&slow, 1, 1);
  ASSERT_EQ(0, pa_core_set_geometry(&fast, 3, 7, 16, 16));
  ASSERT_EQ(0, pa_core_set_geometry(&slow, 3, 7, 16, 16));
  for (int i = 0; i < 100000; ++i) {
    pa_frame fr{};
    const uint64_t r = rng();
    // Mostly terms (any form bits, replace or not), some with a wrong DLC, some CLEAR/LATCH.
    const unsigned pick = static_cast<unsigned>(r % 16u);
    fr.id = static_cast<uint16_t>(PA_ID(PA_FC_TERM, (r >> 8) & 0x7Fu));
    fr.dlc = pick == 0 ? static_cast<uint8_t>((r >> 16) % 9u) : 8;
    for (int b = 0; b < 8; ++b) fr.data[b] = static_cast<uint8_t>(rng());
    if (pick < 6) fr.data[4] = fr.data[5] = fr.data[6] = fr.data[7] = 0;
    if (pick == 15) {
      fr.id = PA_ID(PA_FC_CONTROL, 0);
      for (int b = 1; b < 8; ++b) fr.data[b] = 0;
      fr.data[0] = static_cast<uint8_t>(1 + (r >> 20) % 2u);  // CLEAR or LATCH
      fr.data[1] = static_cast<uint8_t>((r >> 24) & 1u);      // HOLD
    }
    // Keep the sum away from saturation: small amplitudes.
    if (fr.id != PA_ID(PA_FC_CONTROL, 0) && (fr.id & 0x3Fu) != 6u) fr.data[1] &= 0x03u;
    pa_msg m;
    uint8_t want = 0;
    if (pa_decode(&fr, &m) == PA_OK)
      want = pa_core_apply(&slow, &m);
    else if (slow.rejects < 0xFFFFu)
      ++slow.rejects;
    ASSERT_EQ(pa_core_handle(&fast, &fr), want) << i;
    ASSERT_EQ(fast.acc, slow.acc) << i;
    ASSERT_EQ(fast.shown, slow.shown) << i;
    ASSERT_EQ(fast.frames, slow.frames) << i;
    ASSERT_EQ(fast.rejects, slow.rejects) << i;
    ASSERT_EQ(fast.hold, slow.hold) << i;
  }
}

}  // namespace
