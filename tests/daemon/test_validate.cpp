// Plan and command validation: exact frames for good plans, a reason for every bad one.
#include <gtest/gtest.h>  // TEST, EXPECT_*

#include <cmath>   // NAN, INFINITY
#include <cstdio>  // std::snprintf
#include <string>  // std::string
#include <vector>  // std::vector

#include "pinarray/command_t.hpp"  // pinarray::command_t
#include "plan_validate.hpp"       // validate_plan, plan_from_bytes
#include "test_helpers.hpp"        // testing_pa::item, plan, frame

using namespace pinarrayd;
using pinarray::plan_t;
using testing_pa::frame;
using testing_pa::item;
using testing_pa::plan;

namespace {
const Layout kL = Layout::raster(4, 4);
std::string why(const plan_t& p) {
  const PlanResult r = validate_plan(p, kL);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(r.plan.frames.empty());
  return r.reason;
}
}  // namespace

TEST(Validate, ProgressivePlanGivesExactlyItsFrames) {
  const plan_t p = plan({item(PA_K_T_RBF, 0, {-32768, 65535, 32767, -32768}, true),
                         item(PA_K_T_DCT2D, 0, {1000, 3, 2}), item(PA_K_SETPOINT, 5, {131072})});
  const PlanResult r = validate_plan(p, kL);
  ASSERT_TRUE(r.ok) << r.reason;
  ASSERT_EQ(r.plan.frames.size(), 3u);
  EXPECT_TRUE(testing_pa::same(r.plan.frames[0],
                               frame(PA_K_T_RBF, 0, {-32768, 65535, 32767, -32768}, true)));
  EXPECT_EQ(r.plan.frames[0].id, 0x100 | 0x40 | 5);
  EXPECT_TRUE(testing_pa::same(r.plan.frames[1], frame(PA_K_T_DCT2D, 0, {1000, 3, 2})));
  EXPECT_EQ(r.plan.frames[2].id, PA_ID(PA_FC_SETPOINT, 5));
  EXPECT_EQ(r.plan.id, 1);
}

TEST(Validate, LatchedAndClearFirstAddTheirFrames) {
  plan_t p = plan({item(PA_K_T_DCT1D, 0, {500, 1})}, plan_t::DISPLAY_LATCHED);
  PlanResult r = validate_plan(p, kL);
  ASSERT_TRUE(r.ok) << r.reason;
  ASSERT_EQ(r.plan.frames.size(), 3u);
  EXPECT_TRUE(testing_pa::same(r.plan.frames[0], frame(PA_K_CTL_CLEAR, 0, {1})));
  EXPECT_TRUE(testing_pa::same(r.plan.frames[2], frame(PA_K_CTL_LATCH, 0, {})));
  p = plan({item(PA_K_T_DCT1D, 0, {500, 1})}, plan_t::DISPLAY_PROGRESSIVE, true);
  r = validate_plan(p, kL);
  ASSERT_TRUE(r.ok);
  ASSERT_EQ(r.plan.frames.size(), 2u);
  EXPECT_TRUE(testing_pa::same(r.plan.frames[0], frame(PA_K_CTL_CLEAR, 0, {0})));
}

TEST(Validate, RejectsWithReasons) {
  plan_t p = plan({item(PA_K_T_RBF, 0, {0, 0, 0, 0})});
  p.version = 1;  // before streaming (first_item, more)
  EXPECT_NE(why(p).find("version"), std::string::npos);
  p = plan({item(PA_K_T_RBF, 0, {0, 0, 0, 0})}, 3);
  EXPECT_NE(why(p).find("display"), std::string::npos);
  p = plan({item(PA_K_T_RBF, 0, {0, 0, 0, 0})});
  p.rows = 8;
  EXPECT_NE(why(p).find("the array is 4x4"), std::string::npos);
  p.rows = 4;
  p.t_msg_s = NAN;
  EXPECT_NE(why(p).find("t_msg"), std::string::npos);
  p.t_msg_s = INFINITY;
  why(p);
  p.t_msg_s = 0.00001;
  why(p);
  p.t_msg_s = 0;
  p.num_items = 5;  // disagrees with the items present
  EXPECT_NE(why(p).find("num_items"), std::string::npos);
  // Out-of-range raw fields are errors, never clamped.
  EXPECT_NE(why(plan({item(PA_K_T_RBF, 0, {40000, 0, 0, 0})})).find("A = 40000"),
            std::string::npos);
  EXPECT_NE(why(plan({item(PA_K_T_DCT2D, 0, {0, 256, 0})})).find("U = 256"), std::string::npos);
  EXPECT_NE(why(plan({item(PA_K_SETPOINT, 1, {131073})})).find("VALUE"), std::string::npos);
  EXPECT_NE(why(plan({item(PA_K_T_GABOR2D, 0, {0, 0, -129, 0, 0, 0, 0})})).find("KY"),
            std::string::npos);
  // Fields beyond the kind's count must be zero.
  EXPECT_NE(why(plan({item(PA_K_T_DCT1D, 0, {1, 1, 7})})).find("field[2]"), std::string::npos);
  EXPECT_NE(why(plan({item(99, 0, {})})).find("unknown kind"), std::string::npos);
  EXPECT_NE(why(plan({item(0, 0, {})})).find("unknown kind"), std::string::npos);
  EXPECT_NE(why(plan({item(PA_K_ESTOP, 0, {})})).find("command"), std::string::npos);
  EXPECT_NE(why(plan({item(PA_K_FEEDBACK, 1, {})})).find("module -> host"), std::string::npos);
  EXPECT_NE(why(plan({item(PA_K_T_RBF, 3, {0, 0, 0, 0})})).find("node must be 0"),
            std::string::npos);
  EXPECT_NE(why(plan({item(PA_K_SETPOINT, 17, {0})})).find("not in the array layout"),
            std::string::npos);
  EXPECT_NE(why(plan({item(PA_K_SETPOINT, 200, {0})})).find("0..127"), std::string::npos);
  EXPECT_NE(why(plan({item(PA_K_SETPOINT, 1, {0}, true)})).find("replace"), std::string::npos);
  EXPECT_NE(why(plan({item(PA_K_CFG_LIMITS, 1, {100, 50, 0})})).find("MIN above MAX"),
            std::string::npos);
  EXPECT_NE(why(plan({item(PA_K_CFG_GEOMETRY, 0, {0, 0, 3, 3, 0})})).find("needs a node"),
            std::string::npos);
  EXPECT_NE(why(plan({})).find("without frames"), std::string::npos);
  EXPECT_NE(why(plan({item(PA_K_CTL_LATCH, 0, {})}, plan_t::DISPLAY_LATCHED)).find("own CLEAR"),
            std::string::npos);
  std::vector<pinarray::plan_item_t> many(kMaxPlanItems + 1, item(PA_K_T_DCT1D, 0, {1, 1}));
  why(plan(many));
}

TEST(Validate, ThirtyTwoBitPatternsAreFullRange) {
  // T_WAVE.K and CFG_ASSIGN.UID are unsigned 32-bit: the int32 carries the bit pattern.
  const PlanResult r = validate_plan(plan({item(PA_K_T_WAVE, 0, {-1, 100, -100})}), kL);
  ASSERT_TRUE(r.ok) << r.reason;
  EXPECT_EQ(r.plan.frames[0].data[0], 0xFF);
  EXPECT_EQ(r.plan.frames[0].data[3], 0xFF);
}

TEST(Validate, WireChecksCatchWhatTheGeneratedDecoderTrusts) {
  std::vector<uint8_t> b = testing_pa::bytes(plan({item(PA_K_T_DCT1D, 0, {1, 1})}));
  EXPECT_TRUE(plan_from_bytes(b.data(), b.size(), kL).ok);
  // num_items is the 4 bytes before the single 33-byte item.
  std::vector<uint8_t> huge = b;
  const size_t at = huge.size() - 33 - 4;
  huge[at] = 0x7F;
  EXPECT_NE(plan_from_bytes(huge.data(), huge.size(), kL).reason.find("num_items"),
            std::string::npos);
  huge[at] = 0xFF;  // negative
  EXPECT_NE(plan_from_bytes(huge.data(), huge.size(), kL).reason.find("negative"),
            std::string::npos);
  // The source string length is after fingerprint, utime, version, layout_hash, plan_id (32).
  std::vector<uint8_t> s = b;
  s[32] = 0x80;
  EXPECT_FALSE(plan_from_bytes(s.data(), s.size(), kL).ok);
  s = b;
  s[32] = s[33] = s[34] = s[35] = 0;  // zero length: the decoder would assign(len - 1)
  EXPECT_NE(plan_from_bytes(s.data(), s.size(), kL).reason.find("source"), std::string::npos);
  b.push_back(0);
  EXPECT_FALSE(plan_from_bytes(b.data(), b.size(), kL).ok);
  EXPECT_FALSE(plan_from_bytes(b.data(), 5, kL).ok);
  EXPECT_FALSE(plan_from_bytes(nullptr, 0, kL).ok);
}

// Skew: a planner (or any client) built from another protocol.h makes frames this daemon would
// read differently. Its plans and commands are rejected with both hashes named; an e-stop is not.
TEST(Validate, LayoutHashSkewIsRejectedNamingBothHashes) {
  pinarray::plan_t p = plan({item(PA_K_T_DCT1D, 0, {1, 1})});
  ASSERT_TRUE(validate_plan(p, kL).ok);
  p.layout_hash = static_cast<int32_t>(PA_LAYOUT_HASH ^ 0x00010000u);
  for (const PlanResult& r : {validate_plan(p, kL), [&] {
                                const std::vector<uint8_t> b = testing_pa::bytes(p);
                                return plan_from_bytes(b.data(), b.size(), kL);
                              }()}) {
    EXPECT_FALSE(r.ok);
    char theirs[16], ours[16];
    std::snprintf(theirs, sizeof theirs, "0x%08x", PA_LAYOUT_HASH ^ 0x00010000u);
    std::snprintf(ours, sizeof ours, "0x%08x", PA_LAYOUT_HASH);
    EXPECT_NE(r.reason.find(theirs), std::string::npos) << r.reason;
    EXPECT_NE(r.reason.find(ours), std::string::npos) << r.reason;
    EXPECT_NE(r.reason.find("frame layout"), std::string::npos) << r.reason;
  }
  p.layout_hash = 0;  // a client that never set it
  EXPECT_NE(validate_plan(p, kL).reason.find("0x00000000"), std::string::npos);

  pinarray::command_t c{};
  c.version = pinarray::command_t::VERSION;
  c.layout_hash = static_cast<int32_t>(PA_LAYOUT_HASH ^ 1u);
  c.command = pinarray::command_t::HOME;
  const CommandResult home = validate_command(c, kL);
  EXPECT_FALSE(home.ok);
  EXPECT_NE(home.reason.find("command made for frame layout"), std::string::npos) << home.reason;
  c.command = pinarray::command_t::ESTOP;
  const CommandResult stop = validate_command(c, kL);
  ASSERT_TRUE(stop.ok) << "an e-stop is never refused: " << stop.reason;
  EXPECT_EQ(stop.action, CommandAction::Estop);
}

TEST(Validate, Commands) {
  pinarray::command_t c{};
  c.version = pinarray::command_t::VERSION;
  c.layout_hash = static_cast<int32_t>(PA_LAYOUT_HASH);
  c.command = pinarray::command_t::FEEDBACK;
  c.node = 0;
  c.period_s = 0.5;
  CommandResult r = validate_command(c, kL);
  ASSERT_TRUE(r.ok) << r.reason;
  EXPECT_TRUE(testing_pa::same(r.frame, frame(PA_K_CTL_FEEDBACK, 0, {50})));
  c.period_s = 0.505;
  EXPECT_FALSE(validate_command(c, kL).ok);
  c.period_s = 3.0;
  EXPECT_FALSE(validate_command(c, kL).ok);
  c.period_s = NAN;
  EXPECT_FALSE(validate_command(c, kL).ok);
  c.period_s = 0;
  c.command = pinarray::command_t::ESTOP;
  r = validate_command(c, kL);
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(r.action, CommandAction::Estop);
  EXPECT_EQ(r.frame.id, 0);
  c.command = 42;
  EXPECT_NE(validate_command(c, kL).reason.find("unknown command"), std::string::npos);
  c.command = pinarray::command_t::HOME;
  c.node = 99;
  EXPECT_FALSE(validate_command(c, kL).ok);
}

TEST(Validate, ModuleAddressingSendsOwnModulesAndKeepsEverySlot) {
  // A 4x8 array split over two buses; this daemon holds modules 17..32 (rows 2 and 3) as nodes
  // 1..16. One latched plan for the whole array: setpoints to modules 3, 20, 32, a term.
  const Layout bus2 = Layout::window(4, 8, 17, 16);
  ASSERT_EQ(bus2.check(), "");
  plan_t p = plan({item(PA_K_SETPOINT, 3, {1000}), item(PA_K_SETPOINT, 20, {2000}),
                   item(PA_K_T_DCT1D, 0, {500, 1}), item(PA_K_SETPOINT, 32, {3000})},
                  plan_t::DISPLAY_LATCHED);
  p.rows = 4;
  p.cols = 8;
  p.addressing = plan_t::ADDRESS_MODULE;
  p.start_utime = 1700000000000000;
  const PlanResult r = validate_plan(p, bus2);
  ASSERT_TRUE(r.ok) << r.reason;
  EXPECT_EQ(r.start_utime, p.start_utime);
  // CLEAR(hold) 0, [module 3 elsewhere: slot 1 empty], 20 -> node 4 at slot 2, term 3,
  // 32 -> node 16 at slot 4, LATCH 5: the same slots on every bus, so LATCH goes together.
  ASSERT_EQ(r.plan.frames.size(), 5u);
  EXPECT_EQ(r.plan.slots, (std::vector<int32_t>{0, 2, 3, 4, 5}));
  EXPECT_TRUE(testing_pa::same(r.plan.frames[1], frame(PA_K_SETPOINT, 4, {2000})));
  EXPECT_TRUE(testing_pa::same(r.plan.frames[3], frame(PA_K_SETPOINT, 16, {3000})));
  EXPECT_TRUE(testing_pa::same(r.plan.frames[4], frame(PA_K_CTL_LATCH, 0, {})));

  // The other bus of the same array gets module 3 (node 3) and the term in the same slots.
  const PlanResult r1 = validate_plan(p, Layout::window(4, 8, 1, 16));
  ASSERT_TRUE(r1.ok) << r1.reason;
  EXPECT_EQ(r1.plan.slots, (std::vector<int32_t>{0, 1, 3, 5}));
  EXPECT_TRUE(testing_pa::same(r1.plan.frames[1], frame(PA_K_SETPOINT, 3, {1000})));

  // A bus none of whose modules is addressed still accepts the plan (it replaces the old one).
  plan_t only = plan({item(PA_K_SETPOINT, 3, {1000})});
  only.rows = 4;
  only.cols = 8;
  only.addressing = plan_t::ADDRESS_MODULE;
  const PlanResult none = validate_plan(only, bus2);
  ASSERT_TRUE(none.ok) << none.reason;
  EXPECT_TRUE(none.plan.frames.empty());
}

TEST(Validate, ModuleAddressingRejectsAlikeOnEveryBus) {
  const Layout bus2 = Layout::window(4, 8, 17, 16);
  plan_t p = plan({item(PA_K_SETPOINT, 33, {1000})});
  p.rows = 4;
  p.cols = 8;
  p.addressing = plan_t::ADDRESS_MODULE;
  PlanResult r = validate_plan(p, bus2);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.reason.find("module 33 outside 1..32"), std::string::npos) << r.reason;
  // A bad field of a module on another bus is still an error here: all buses reject it.
  p = plan({item(PA_K_SETPOINT, 3, {70000000})});
  p.rows = 4;
  p.cols = 8;
  p.addressing = plan_t::ADDRESS_MODULE;
  r = validate_plan(p, bus2);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.reason.find("VALUE"), std::string::npos) << r.reason;
  p = plan({item(PA_K_SETPOINT, 3, {1000})});
  p.addressing = 5;
  EXPECT_NE(why(p).find("unknown addressing"), std::string::npos);
  p = plan({item(PA_K_T_DCT1D, 0, {500, 1})});
  p.start_utime = -1;
  EXPECT_NE(why(p).find("start_utime"), std::string::npos);
  p = plan({item(PA_K_SETPOINT, 3, {1000})});
  p.rows = p.cols = 0;
  p.addressing = plan_t::ADDRESS_MODULE;
  EXPECT_NE(why(p).find("needs the plan's rows and cols"), std::string::npos);
}

TEST(Validate, StreamedPartsGetClearBeforeTheFirstAndLatchAfterTheLast) {
  auto part = [](int first, bool more, int8_t display, bool clear_first, int n = 1) {
    std::vector<pinarray::plan_item_t> items;
    for (int i = 0; i < n; ++i) items.push_back(item(PA_K_T_DCT1D, 0, {500 + i, 1}));
    plan_t p = plan(items, display, clear_first);
    p.first_item = first;
    p.more = more;
    return p;
  };
  const int8_t L = plan_t::DISPLAY_LATCHED, P = plan_t::DISPLAY_PROGRESSIVE;
  PlanResult r = validate_plan(part(0, true, L, false, 2), kL);  // CLEAR(hold), 2, no LATCH
  ASSERT_TRUE(r.ok) << r.reason;
  ASSERT_EQ(r.plan.frames.size(), 3u);
  EXPECT_TRUE(testing_pa::same(r.plan.frames[0], frame(PA_K_CTL_CLEAR, 0, {1})));
  EXPECT_EQ(r.slots, 3);
  EXPECT_TRUE(r.more);
  r = validate_plan(part(2, true, L, false), kL);  // a middle part: its item only
  ASSERT_TRUE(r.ok) << r.reason;
  ASSERT_EQ(r.plan.frames.size(), 1u);
  EXPECT_EQ(r.first_item, 2);
  r = validate_plan(part(3, false, L, false), kL);  // the last: item, LATCH
  ASSERT_TRUE(r.ok) << r.reason;
  ASSERT_EQ(r.plan.frames.size(), 2u);
  EXPECT_TRUE(testing_pa::same(r.plan.frames[1], frame(PA_K_CTL_LATCH, 0, {})));
  r = validate_plan(part(3, false, L, false, 0), kL);  // an empty last part: just the LATCH
  ASSERT_TRUE(r.ok) << r.reason;
  ASSERT_EQ(r.plan.frames.size(), 1u);
  r = validate_plan(part(3, false, P, true, 0), kL);  // empty last part, progressive: nothing
  ASSERT_TRUE(r.ok) << r.reason;
  EXPECT_TRUE(r.plan.frames.empty());
  r = validate_plan(part(4, true, P, true), kL);  // clear_first only before part 0
  ASSERT_TRUE(r.ok) << r.reason;
  ASSERT_EQ(r.plan.frames.size(), 1u);
  r = validate_plan(part(0, true, P, true), kL);
  ASSERT_TRUE(r.ok) << r.reason;
  ASSERT_EQ(r.plan.frames.size(), 2u);
  EXPECT_NE(why(part(4, true, P, true, 0)).find("must be the last"), std::string::npos);
  EXPECT_NE(why(part(-1, true, P, true)).find("first_item"), std::string::npos);
  EXPECT_NE(why(part(4096, true, P, true)).find("beyond 4096"), std::string::npos);
  plan_t shared = part(0, true, P, true);
  shared.start_utime = 5;
  EXPECT_NE(why(shared).find("start_utime 0"), std::string::npos);
  // Item numbers in reasons are the item's place in the whole plan.
  plan_t bad = part(7, true, P, false, 2);
  bad.items[1].field[0] = 40000;
  EXPECT_NE(why(bad).find("item 8"), std::string::npos) << why(bad);
  // The wire pre-check knows the new fields' bytes: a streamed part passes it.
  const std::vector<uint8_t> b = testing_pa::bytes(part(5, true, L, false, 3));
  EXPECT_EQ(check_plan_wire(b.data(), b.size()), "");
  EXPECT_TRUE(plan_from_bytes(b.data(), b.size(), kL).ok);
}
