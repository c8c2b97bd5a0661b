// Seeded random run of >= 10^6 LCM messages through pre-check -> decode -> validation -> frames
// -> module core, built with ASan/UBSan: no crash, no frame that does not decode exactly.
#include <gtest/gtest.h>  // TEST, EXPECT_*

#include <cmath>   // NAN
#include <random>  // std::mt19937_64

#include "pinarray/command_t.hpp"  // pinarray::command_t
#include "pinarray/module_core.h"  // pa_core_handle
#include "plan_validate.hpp"       // plan_from_bytes, command_from_bytes
#include "test_helpers.hpp"        // testing_pa::item, plan, bytes

using namespace pinarrayd;

namespace {

const Layout kL = Layout::raster(4, 4);
const Layout kW = Layout::window(4, 4, 5, 8);  // one bus of a split array: modules 5..12

// Field values biased toward the edges of their ranges, where mistakes live.
int32_t edge_value(std::mt19937_64& rng) {
  static const int32_t edges[] = {0,       1,       -1,        127,      128,   -128,   -129,
                                  255,     256,     511,       512,      4095,  4096,   32767,
                                  32768,   -32768,  -32769,    65535,    65536, 131072, 131073,
                                  -131072, -131073, INT32_MAX, INT32_MIN};
  if (rng() % 3 == 0) return static_cast<int32_t>(rng());
  return edges[rng() % (sizeof(edges) / sizeof(edges[0]))];
}

// Mostly valid items: a term or setpoint with small in-range values, one field at an edge.
pinarray::plan_item_t near_valid_item(std::mt19937_64& rng) {
  pinarray::plan_item_t it{};
  const bool term = rng() % 4 != 0;
  it.kind = static_cast<int16_t>(term ? static_cast<int>(PA_K_T_DCT1D + rng() % 6)
                                      : static_cast<int>(PA_K_SETPOINT));
  it.node = static_cast<int16_t>(term ? 0 : 1 + rng() % 16);
  it.replace = term && rng() % 2;
  const uint8_t nf = pa_kind_nfields(static_cast<uint8_t>(it.kind));
  for (int i = 0; i < nf; ++i) it.field[i] = static_cast<int32_t>(rng() % 64);
  if (rng() % 4 == 0) it.field[rng() % nf] = edge_value(rng);
  return it;
}

pinarray::plan_t random_plan(std::mt19937_64& rng) {
  std::vector<pinarray::plan_item_t> items(rng() % 12);
  if (rng() % 2) {
    for (auto& it : items) it = near_valid_item(rng);
    return testing_pa::plan(std::move(items), static_cast<int8_t>(rng() % 3), rng() % 4 == 0,
                            static_cast<int64_t>(rng()));
  }
  for (auto& it : items) {
    it.kind = static_cast<int16_t>(rng() % 8 == 0 ? static_cast<int16_t>(rng())
                                                  : static_cast<int16_t>(rng() % (PA_K_COUNT + 1)));
    it.node =
        static_cast<int16_t>(rng() % 4 == 0 ? static_cast<int16_t>(rng())
                                            : (rng() % 2 ? 0 : static_cast<int16_t>(rng() % 20)));
    it.replace = rng() % 2;
    const uint8_t nf =
        pa_kind_nfields(static_cast<uint8_t>(it.kind > 0 && it.kind < PA_K_COUNT ? it.kind : 0));
    for (int i = 0; i < 7; ++i) {
      it.field[i] = (i < nf || rng() % 16 == 0) ? edge_value(rng) : 0;
      // Mostly in range, so validation gets past the first field.
      if (i < nf && rng() % 2) it.field[i] = static_cast<int32_t>(rng() % 64);
    }
  }
  pinarray::plan_t p = testing_pa::plan(std::move(items), static_cast<int8_t>(rng() % 4),
                                        rng() % 2 != 0, static_cast<int64_t>(rng()));
  if (rng() % 8 == 0) p.rows = static_cast<int16_t>(rng() % 6);
  if (rng() % 8 == 0) p.version = static_cast<int32_t>(rng() % 3);
  const double tm[] = {0, 0.001, 0.0001, 0.2, NAN, INFINITY, -0.005, 0.005};
  p.t_msg_s = rng() % 4 == 0 ? tm[rng() % 8] : 0;
  if (rng() % 16 == 0) p.source.assign(rng() % 400, 'x');
  if (rng() % 2) p.addressing = static_cast<int8_t>(rng() % 8 == 0 ? rng() % 256 : 1);
  if (rng() % 4 == 0) p.start_utime = static_cast<int64_t>(rng()) >> (rng() % 64);
  return p;
}

void mutate(std::vector<uint8_t>& b, std::mt19937_64& rng) {
  const int n = 1 + static_cast<int>(rng() % 4);
  for (int k = 0; k < n && !b.empty(); ++k) {
    switch (rng() % 5) {
      case 0:
        b[rng() % b.size()] ^= static_cast<uint8_t>(1u << (rng() % 8));
        break;
      case 1:
        b[rng() % b.size()] = static_cast<uint8_t>(rng());
        break;
      case 2:
        b.resize(rng() % (b.size() + 1));
        break;
      case 3:
        b.insert(b.begin() + static_cast<std::ptrdiff_t>(rng() % (b.size() + 1)),
                 static_cast<uint8_t>(rng()));
        break;
      default:  // a plausible-looking length somewhere: 0x7FFFFFFF, 0, -1
        if (b.size() >= 4) {
          const size_t at = rng() % (b.size() - 3);
          const uint8_t v = (rng() % 3 == 0) ? 0x00 : (rng() % 2 ? 0x7F : 0xFF);
          b[at] = v;
          b[at + 1] = b[at + 2] = (v == 0x7F ? 0xFF : v);
        }
    }
  }
}

}  // namespace

TEST(FuzzPlanPath, MillionInputsNoCrashAndExactFrames) {
  std::mt19937_64 rng(20240531);
  const long kInputs = 1000000;
  long accepted = 0, accepted_empty = 0, rejected = 0, frames = 0, cmd_ok = 0;
  pa_core core;
  pa_core_init(&core, 1, 1);
  pa_core_set_geometry(&core, 1, 2, 4, 4);
  for (long i = 0; i < kInputs; ++i) {
    std::vector<uint8_t> b;
    const unsigned mode = static_cast<unsigned>(i % 10);
    if (mode < 5) {
      b = testing_pa::bytes(random_plan(rng));  // structurally valid, values random
      if (mode == 4) mutate(b, rng);
    } else if (mode < 7) {
      b = testing_pa::bytes(random_plan(rng));
      mutate(b, rng);
    } else if (mode == 7) {
      b.resize(rng() % 300);  // noise, with a correct fingerprint half of the time
      for (auto& x : b) x = static_cast<uint8_t>(rng());
      if (rng() % 2 && b.size() >= 8) {
        const int64_t h = pinarray::plan_t::getHash();
        for (int k = 0; k < 8; ++k)
          b[static_cast<size_t>(k)] =
              static_cast<uint8_t>(static_cast<uint64_t>(h) >> (56 - 8 * k));
      }
    } else {
      pinarray::command_t c{};
      c.version = rng() % 8 ? pinarray::command_t::VERSION : static_cast<int32_t>(rng());
      c.layout_hash = static_cast<int32_t>(rng() % 8 ? PA_LAYOUT_HASH : rng());
      c.command = static_cast<int8_t>(rng() % 12);
      c.node = static_cast<int16_t>(rng() % 4 ? rng() % 18 : rng());
      const double ps[] = {0, 0.01, 0.5, 2.55, 2.56, -1, NAN, INFINITY, 0.123};
      c.period_s = ps[rng() % 9];
      std::vector<uint8_t> cb(static_cast<size_t>(c.getEncodedSize()));
      c.encode(cb.data(), 0, static_cast<int>(cb.size()));
      if (mode == 9) mutate(cb, rng);
      const CommandResult r = command_from_bytes(cb.data(), cb.size(), kL);
      if (r.ok) {
        ++cmd_ok;
        if (r.action != CommandAction::Cancel) {
          pa_msg m{};
          ASSERT_EQ(pa_decode(&r.frame, &m), PA_OK);
        }
      } else {
        ASSERT_FALSE(r.reason.empty());
      }
      continue;
    }
    const PlanResult r = plan_from_bytes(b.data(), b.size(), i % 3 == 0 ? kW : kL);
    if (!r.ok) {
      ++rejected;
      ASSERT_FALSE(r.reason.empty());
      ASSERT_TRUE(r.plan.frames.empty());
      continue;
    }
    ++accepted;
    // Empty only when every item addressed a module of another bus.
    if (r.plan.frames.empty()) ++accepted_empty;
    ASSERT_LE(r.plan.frames.size(), kMaxPlanItems + 2);
    ASSERT_TRUE(r.plan.slots.size() == r.plan.frames.size());
    for (size_t k = 1; k < r.plan.slots.size(); ++k)
      ASSERT_GT(r.plan.slots[k], r.plan.slots[k - 1]);
    for (const pa_frame& f : r.plan.frames) {
      pa_msg m{};
      ASSERT_EQ(pa_decode(&f, &m), PA_OK) << "a frame that does not decode was accepted";
      pa_core_handle(&core, &f);  // and the module side takes it without UB
      ++frames;
    }
  }
  std::printf("fuzz: %ld inputs, %ld plans accepted, %ld rejected, %ld frames, %ld commands ok\n",
              kInputs, accepted, rejected, frames, cmd_ok);
  // The generator must reach both sides of the validator, or the run proves little.
  EXPECT_GT(accepted, kInputs / 50);
  EXPECT_LT(accepted_empty, accepted / 2);
  EXPECT_GT(rejected, kInputs / 5);
  EXPECT_GT(cmd_ok, 1000);
}
