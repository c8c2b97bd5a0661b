// Host tests of the Nano module logic: golden vectors, every control frame, homing, limits,
// command timeout, latch, PID on the actuator model, EEPROM image, CAN timing and filters.
#include <gtest/gtest.h>  // TEST, EXPECT_*

#include <cmath>    // std::fabs
#include <fstream>  // std::ifstream
#include <string>   // std::string

#include <nlohmann/json.hpp>  // nlohmann::json: tests/golden/vectors.json

#include "rig.hpp"  // rig::Rig, rig::control, rig::encode

extern "C" {
#include "can_setup.h"           // pa_can_timing_for, pa_can_filters_for
#include "config.h"              // pa_cfg_*
#include "pinarray/term_eval.h"  // pa_eval, pa_geom_init
}

using rig::control;
using rig::encode;
using rig::msg;
using rig::Rig;

namespace {

pa_frame geometry(uint8_t node, uint8_t x, uint8_t y, uint16_t cols, uint16_t rows,
                  uint16_t level = 0) {
  pa_msg m = msg(PA_K_CFG_GEOMETRY, node);
  m.f[PA_CFG_GEOMETRY_COL] = x;
  m.f[PA_CFG_GEOMETRY_ROW] = y;
  m.f[PA_CFG_GEOMETRY_COLS_M1] = cols - 1;
  m.f[PA_CFG_GEOMETRY_ROWS_M1] = rows - 1;
  m.f[PA_CFG_GEOMETRY_LEVEL] = level;
  return encode(m);
}

pa_frame term_dct1d(int16_t a, uint16_t t, bool replace = false) {
  pa_msg m = msg(PA_K_T_DCT1D);
  m.replace = replace ? 1 : 0;
  m.f[PA_T_DCT1D_A] = a;
  m.f[PA_T_DCT1D_T] = t;
  return encode(m);
}

pa_msg decoded(const pa_frame& f) {
  pa_msg m{};
  EXPECT_EQ(pa_decode(&f, &m), PA_OK);
  return m;
}

const char* golden_path() {
  return PA_GOLDEN_JSON;
}

}  // namespace

// --- golden vectors --------------------------------------------------------------------------

TEST(NanoGolden, TermFramesAccumulateTheVectorsValues) {
  std::ifstream in(golden_path());
  if (!in) GTEST_SKIP() << "no " << golden_path() << " yet (tests below use pa_eval directly)";
  nlohmann::json j = nlohmann::json::parse(in);
  ASSERT_EQ(j.at("layout_hash").get<uint32_t>(), PA_LAYOUT_HASH);
  int checked = 0;
  for (const auto& v : j.at("frames")) {
    if (!v.contains("eval")) continue;
    pa_frame fr{};
    fr.id = v.at("id").get<uint16_t>();
    fr.dlc = v.at("dlc").get<uint8_t>();
    for (int i = 0; i < 8; ++i) fr.data[i] = v.at("data")[i].get<uint8_t>();
    for (const auto& e : v.at("eval")) {
      Rig r;
      r.rx(geometry(1, e.at("x").get<uint8_t>(), e.at("y").get<uint8_t>(),
                    e.at("cols").get<uint16_t>(), e.at("rows").get<uint16_t>()));
      r.rx(control(1));  // CLEAR
      r.rx(fr);
      ASSERT_EQ(r.mod.core.acc, e.at("hu").get<int32_t>()) << v.at("name") << " at " << e.dump();
      ++checked;
    }
  }
  EXPECT_GT(checked, 100);
}

TEST(NanoGolden, DecodeVectorsRejectOrAcceptAsSpecified) {
  std::ifstream in(golden_path());
  if (!in) GTEST_SKIP() << "no golden vectors yet";
  nlohmann::json j = nlohmann::json::parse(in);
  for (const auto& v : j.at("decode")) {
    pa_frame fr{};
    fr.id = v.at("id").get<uint16_t>();
    fr.dlc = v.at("dlc").get<uint8_t>();
    for (int i = 0; i < 8; ++i) fr.data[i] = v.at("data")[i].get<uint8_t>();
    Rig r;
    r.rx(term_dct1d(1000, 0));
    int32_t acc = r.mod.core.acc;
    r.rx(fr);
    bool ok = v.at("status").get<std::string>() == "OK";
    EXPECT_EQ(r.mod.core.rejects, ok ? 0 : 1) << v.at("name");
    if (!ok) {
      EXPECT_EQ(r.mod.core.acc, acc) << v.at("name");
    }
  }
}

TEST(NanoTerms, AccumulatorIsTheSumOfPaEval) {
  Rig r;
  r.rx(geometry(1, 2, 1, 4, 4));
  pa_geom g;
  ASSERT_EQ(pa_geom_init(&g, 2, 1, 4, 4), 0);
  int32_t sum = 0;
  for (uint16_t t = 0; t < 16; ++t) {
    pa_frame f = term_dct1d((int16_t)(1000 * t - 7000), t);
    pa_msg m = decoded(f);
    sum += pa_eval(&g, &m);
    r.rx(f);
  }
  EXPECT_EQ(r.mod.core.acc, sum);
  r.rx(term_dct1d(500, 3, true));  // replace: clears first
  pa_msg m = decoded(term_dct1d(500, 3, true));
  EXPECT_EQ(r.mod.core.acc, pa_eval(&g, &m));
}

// --- every control frame ---------------------------------------------------------------------

TEST(NanoControl, EnableHomeAndDisable) {
  Rig r(4.0);
  r.rx(control(4));  // ENABLE
  r.tick();
  EXPECT_TRUE(r.mod.snap.flags & PA_FLAG_ENABLED);
  EXPECT_EQ(r.out.pwm, 0) << "not homed: no position control yet";
  r.enable_and_home();
  ASSERT_TRUE(r.mod.status & PA_FLAG_HOMED);
  r.rx(control(5));  // DISABLE
  r.tick();
  EXPECT_EQ(r.out.pwm, 0);
  EXPECT_FALSE(r.mod.snap.flags & PA_FLAG_ENABLED);
  EXPECT_EQ(r.mod.mode, PA_MODE_IDLE);
}

TEST(NanoControl, EstopBrakesLatchesAndResetLeavesDisabled) {
  Rig r;
  r.enable_and_home();
  r.rx(rig::setpoint(1, 30000));
  r.run_ms(50);
  pa_frame es{};
  es.id = PA_ID(PA_FC_ESTOP, 0);
  es.dlc = 0;
  r.rx(es);
  r.tick();
  EXPECT_EQ(r.out.brake, 1);
  EXPECT_EQ(r.out.pwm, 0);
  r.rx(control(4));  // ENABLE is refused while e-stopped
  r.tick();
  EXPECT_EQ(r.out.brake, 1);
  r.rx(control(10));  // ESTOP_RESET
  r.tick();
  EXPECT_EQ(r.out.brake, 0);
  EXPECT_FALSE(r.mod.snap.flags & PA_FLAG_ENABLED);
  r.rx(control(4));
  r.run_ms(800);
  EXPECT_NEAR(r.mm_pos(), 30000 * 70.0 / 65536, 0.05) << "homed state survives the e-stop";
}

TEST(NanoControl, ClearHoldLatchShowsThePlanAtOnce) {
  Rig r;
  r.rx(control(1, 0, 1));  // CLEAR HOLD=1
  r.tick();
  EXPECT_TRUE(r.mod.snap.flags & PA_FLAG_HOLD);
  r.rx(term_dct1d(2000, 0));
  r.rx(term_dct1d(1000, 0));
  EXPECT_EQ(r.mod.core.shown, 0) << "display held until LATCH";
  EXPECT_NE(r.mod.core.acc, 0);
  r.rx(control(2));  // LATCH
  EXPECT_EQ(r.mod.core.shown, r.mod.core.acc);
  r.tick();
  EXPECT_FALSE(r.mod.snap.flags & PA_FLAG_HOLD);
  r.rx(control(1, 0, 0));  // CLEAR HOLD=0: progressive
  EXPECT_EQ(r.mod.core.shown, 0);
  r.rx(term_dct1d(2000, 0));
  EXPECT_EQ(r.mod.core.shown, r.mod.core.acc);
}

TEST(NanoControl, HoldFreezesTheDisplay) {
  Rig r;
  r.rx(term_dct1d(2000, 0));
  int32_t shown = r.mod.core.shown;
  r.rx(control(6));  // HOLD
  r.rx(term_dct1d(2000, 0));
  EXPECT_EQ(r.mod.core.shown, shown);
}

TEST(NanoControl, FeedbackOnceAndAtARate) {
  Rig r;
  r.rx(control(7, 0, 0));  // once
  r.tick();
  ASSERT_EQ(r.sent.size(), 1u);
  pa_msg m = decoded(r.sent[0]);
  EXPECT_EQ(m.kind, PA_K_FEEDBACK);
  EXPECT_EQ(m.node, 1);
  r.sent.clear();
  r.rx(control(7, 0, 5));  // every 50 ms
  r.run_ms(1000);
  size_t fb = 0;
  for (const auto& f : r.sent) fb += decoded(f).kind == PA_K_FEEDBACK;
  EXPECT_GE(fb, 19u);
  EXPECT_LE(fb, 21u);
  // Sequence numbers count up.
  uint8_t prev = 0;
  bool first = true;
  for (const auto& f : r.sent) {
    pa_msg x = decoded(f);
    if (x.kind != PA_K_FEEDBACK) continue;
    if (!first) {
      EXPECT_EQ((uint8_t)(prev + 1), (uint8_t)x.f[PA_FEEDBACK_SEQ]);
    }
    prev = (uint8_t)x.f[PA_FEEDBACK_SEQ];
    first = false;
  }
}

TEST(NanoControl, FeedbackCarriesPositionTargetFlagsCounters) {
  Rig r;
  r.enable_and_home();
  r.rx(rig::setpoint(1, 20000));
  r.run_ms(1000);
  r.mod.core.rx_overflows = 3;  // as the driver would set it
  pa_frame bad{};
  bad.id = PA_ID(PA_FC_CONTROL, 1);
  bad.dlc = 8;
  bad.data[0] = 99;  // unknown opcode
  r.rx(bad);
  r.sent.clear();
  r.rx(control(7));
  r.tick();
  ASSERT_EQ(r.sent.size(), 1u);
  pa_msg m = decoded(r.sent[0]);
  EXPECT_NEAR(m.f[PA_FEEDBACK_POSITION], 20000, 47);  // 0.05 mm
  EXPECT_EQ(m.f[PA_FEEDBACK_TARGET], 20000);
  EXPECT_EQ(m.f[PA_FEEDBACK_FLAGS], PA_FLAG_HOMED | PA_FLAG_ENABLED);
  EXPECT_EQ(m.f[PA_FEEDBACK_RX_OVERFLOWS], 3);
  EXPECT_EQ(m.f[PA_FEEDBACK_REJECTS], 1);
}

TEST(NanoControl, HeartbeatSaysVersionAndLayoutHashEverySecond) {
  Rig r;
  r.run_ms(3010);
  int hb = 0;
  pa_msg last{};
  for (const auto& f : r.sent) {
    pa_msg m = decoded(f);
    if (m.kind != PA_K_HEARTBEAT) continue;
    ++hb;
    last = m;
    EXPECT_EQ(m.f[PA_HEARTBEAT_VERSION], PA_PROTOCOL_VERSION);
    EXPECT_EQ((uint32_t)m.f[PA_HEARTBEAT_LAYOUT_HASH], PA_LAYOUT_HASH);
    EXPECT_EQ(f.id, PA_ID(PA_FC_HEARTBEAT, 1));
  }
  EXPECT_EQ(hb, 3);
  EXPECT_EQ(last.f[PA_HEARTBEAT_UPTIME], 3);
}

TEST(NanoControl, StatsFollowEachHeartbeatWithTheCountersOfTheNextTick) {
  Rig r;
  r.rx(control(99, 1));  // unknown opcode: one reject
  r.tec = 97;
  r.rec = 131;
  r.eflg = 0x15;
  r.rx_overflows = 300;  // more than FEEDBACK's 8 bits hold
  r.run_ms(2100);
  std::vector<pa_msg> st;
  int prev = PA_K_NONE;
  for (const auto& f : r.sent) {
    pa_msg m = decoded(f);
    if (m.kind == PA_K_STATS) {
      EXPECT_EQ(prev, PA_K_HEARTBEAT) << "STATS goes out right after HEARTBEAT";
      EXPECT_EQ(f.id, PA_ID(PA_FC_STATS, 1));
      st.push_back(m);
    }
    prev = m.kind;
  }
  ASSERT_EQ(st.size(), 2u);
  for (size_t i = 0; i < st.size(); ++i) {
    EXPECT_EQ(st[i].f[PA_STATS_TEC], 97);
    EXPECT_EQ(st[i].f[PA_STATS_REC], 131);
    EXPECT_EQ(st[i].f[PA_STATS_EFLG], 0x15);
    EXPECT_EQ(st[i].f[PA_STATS_RX_OVERFLOWS], 300);
    EXPECT_EQ(st[i].f[PA_STATS_REJECTS], 1);
    EXPECT_EQ(st[i].f[PA_STATS_SEQ], static_cast<int32_t>(i));
  }
}

// The reject count is 16 bits: STATS carries it whole, FEEDBACK's 8-bit field saturates.
TEST(NanoControl, RejectsCountPast255InStatsAndSaturateInFeedback) {
  Rig r;
  for (int i = 0; i < 300; ++i) r.rx(control(99, 1));  // unknown opcode: one reject each
  EXPECT_EQ(r.mod.core.rejects, 300);
  r.rx(control(7));  // FEEDBACK once
  r.run_ms(1100);
  bool stats = false, feedback = false;
  for (const auto& f : r.sent) {
    const pa_msg m = decoded(f);
    if (m.kind == PA_K_STATS) {
      stats = true;
      EXPECT_EQ(m.f[PA_STATS_REJECTS], 300);
    }
    if (m.kind == PA_K_FEEDBACK) {
      feedback = true;
      EXPECT_EQ(m.f[PA_FEEDBACK_REJECTS], 255);
    }
  }
  EXPECT_TRUE(stats);
  EXPECT_TRUE(feedback);
}

TEST(NanoControl, IdentifyAnswersUidAndGeometry) {
  Rig r;
  r.rx(geometry(1, 3, 2, 8, 4));
  r.rx(control(9));
  r.tick();
  ASSERT_EQ(r.sent.size(), 1u);
  pa_msg m = decoded(r.sent[0]);
  EXPECT_EQ(m.kind, PA_K_IDENT);
  EXPECT_EQ((uint32_t)m.f[PA_IDENT_UID], 0xC0FFEEu);
  EXPECT_EQ(m.f[PA_IDENT_COL], 3);
  EXPECT_EQ(m.f[PA_IDENT_ROW], 2);
  EXPECT_EQ(m.f[PA_IDENT_COLS_M1], 7);
  EXPECT_EQ(m.f[PA_IDENT_ROWS_M1], 3);
}

TEST(NanoControl, FramesForOtherNodesChangeNothing) {
  Rig r;
  r.rx(control(4, 2));  // ENABLE to node 2
  r.rx(rig::setpoint(2, 1000));
  r.tick();
  EXPECT_FALSE(r.mod.snap.flags & PA_FLAG_ENABLED);
  EXPECT_EQ(r.mod.core.acc, 0);
}

TEST(NanoConfig, PidLimitsAssignAndSave) {
  Rig r(4.0, 127);
  pa_msg pid = msg(PA_K_CFG_PID, 127);
  pid.f[PA_CFG_PID_KP] = 100;
  pid.f[PA_CFG_PID_KI] = 10;
  pid.f[PA_CFG_PID_KD] = 2;
  r.rx(encode(pid));
  r.tick();
  EXPECT_EQ(r.mod.pid.kp, 100);
  EXPECT_EQ(r.mod.pid.ki, 10);
  EXPECT_EQ(r.mod.pid.kd, 2);

  pa_msg as = msg(PA_K_CFG_ASSIGN, 0);
  as.f[PA_CFG_ASSIGN_UID] = (int32_t)0xDEADu;  // someone else
  as.f[PA_CFG_ASSIGN_NODE] = 9;
  r.rx(encode(as));
  r.tick();
  EXPECT_EQ(r.mod.snap.node, 127);
  EXPECT_EQ(r.out.refilter, 0);
  as.f[PA_CFG_ASSIGN_UID] = (int32_t)0xC0FFEEu;
  as.f[PA_CFG_ASSIGN_COL] = 5;
  as.f[PA_CFG_ASSIGN_ROW] = 6;
  r.rx(encode(as));
  r.tick();
  EXPECT_EQ(r.mod.snap.node, 9);
  EXPECT_EQ(r.out.refilter, 1) << "new node id: the MCP2515 filters must follow";
  EXPECT_EQ(r.mod.snap.col, 5);
  EXPECT_EQ(r.mod.snap.row, 6);

  pa_frame save{};
  save.id = PA_ID(PA_FC_CONFIG, 9);
  save.dlc = 8;
  save.data[0] = 5;
  r.rx(save);
  r.tick();
  ASSERT_EQ(r.out.save, 1);
  pa_nano_cfg c;
  pa_module_cfg(&r.mod, &c);
  uint8_t img[PA_CFG_SIZE];
  pa_cfg_pack(&c, img);
  pa_nano_cfg back;
  ASSERT_EQ(pa_cfg_unpack(img, &back), 0);
  EXPECT_EQ(back.node, 9);
  EXPECT_EQ(back.col, 5);
  EXPECT_EQ(back.kp, 100);
  EXPECT_EQ(back.uid, 0xC0FFEEu);
  pa_module m2;
  pa_module_init(&m2, &back);  // a reboot with that EEPROM
  EXPECT_EQ(m2.core.node, 9);
  EXPECT_EQ(m2.core.geom.x, 5);
}

// --- homing, limits, timeout -----------------------------------------------------------------

TEST(NanoHoming, FindsTheLowerSwitchAndZeroesThere) {
  Rig r(20.0);  // 50 mm up
  r.enable_and_home();
  ASSERT_TRUE(r.mod.status & PA_FLAG_HOMED);
  EXPECT_LT(r.ms, 2000) << "50 mm at the homing duty";
  r.rx(rig::setpoint(1, 32768));
  r.run_ms(1000);
  EXPECT_NEAR(r.mm_pos(), 35.0, 0.05) << "zero is the switch closure, not the overrun";
}

TEST(NanoHoming, TimesOutWithFaultWhenTheSwitchNeverCloses) {
  Rig r(20.0);
  r.mm.stuck = 1;  // jammed screw: the switch is never reached
  r.rx(control(4));
  r.rx(control(3));
  while (r.ms < 6000 && !(r.mod.status & (PA_FLAG_HOMED | PA_FLAG_FAULT))) r.run_ms(16);
  EXPECT_FALSE(r.mod.status & PA_FLAG_HOMED);
  EXPECT_TRUE(r.mod.status & PA_FLAG_FAULT);
  EXPECT_EQ(r.out.pwm, 0);
  EXPECT_EQ(r.mod.mode, PA_MODE_IDLE);
  EXPECT_GE(r.ms, (long)r.cfg.homing_timeout_ms);
  EXPECT_LT(r.ms, (long)r.cfg.homing_timeout_ms + 100);
}

TEST(NanoHoming, StartingOnTheSwitchHomesAtOnce) {
  Rig r(-0.1);
  r.rx(control(4));
  r.rx(control(3));
  r.tick();
  EXPECT_TRUE(r.mod.status & PA_FLAG_HOMED);
}

TEST(NanoLimits, SoftLimitsClampTheTarget) {
  Rig r;
  pa_msg lim = msg(PA_K_CFG_LIMITS, 1);
  lim.f[PA_CFG_LIMITS_MIN] = 10000;
  lim.f[PA_CFG_LIMITS_MAX] = 40000;
  lim.f[PA_CFG_LIMITS_TIMEOUT] = 0;
  r.rx(encode(lim));
  r.enable_and_home();
  r.rx(rig::setpoint(1, 60000));
  r.run_ms(1200);
  EXPECT_NEAR(r.mm_pos(), 40000 * 70.0 / 65536, 0.05);
  r.rx(rig::setpoint(1, -5000));
  r.run_ms(2000);  // downwards the last counts wait for the integrator to beat stiction
  EXPECT_NEAR(r.mm_pos(), 10000 * 70.0 / 65536, 0.05);
  lim.f[PA_CFG_LIMITS_MIN] = 50000;  // min > max: rejected, limits unchanged
  r.rx(encode(lim));
  EXPECT_EQ(r.mod.core.lim_min, 10000);
}

TEST(NanoLimits, SwitchesBlockTheirDirection) {
  Rig r;
  r.mm.stroke_mm = 69.0;  // the upper switch closes 1 mm below the configured stroke
  r.enable_and_home();
  r.rx(rig::setpoint(1, 65535));  // the full stroke: beyond the upper switch's closure
  r.run_ms(1500);
  EXPECT_TRUE(r.mod.status & PA_FLAG_LIMIT_HI);
  EXPECT_LE(r.out.pwm, 0) << "never drives into a closed switch";
  EXPECT_LE(r.mm_pos(), 70.5);
}

TEST(NanoTimeout, HoldsPositionWhenCommandsStopAndResumes) {
  Rig r;
  pa_msg lim = msg(PA_K_CFG_LIMITS, 1);
  lim.f[PA_CFG_LIMITS_MIN] = 0;
  lim.f[PA_CFG_LIMITS_MAX] = 65535;
  lim.f[PA_CFG_LIMITS_TIMEOUT] = 200;  // ms
  r.rx(encode(lim));
  r.enable_and_home();
  r.rx(rig::setpoint(1, 30000));
  r.run_ms(100);  // on its way up
  r.run_ms(200);  // no frame for 200 ms -> timeout
  ASSERT_TRUE(r.mod.status & PA_FLAG_TIMEOUT);
  double held = r.mod.hold * 2.5 / r.cfg.cpr;
  r.run_ms(800);
  EXPECT_LT(held, 30000 * 70.0 / 65536 - 1.0) << "timed out before reaching the target";
  EXPECT_NEAR(r.mm_pos(), held, 0.5) << "holds where it was, not the stale target";
  for (int i = 0; i < 10; ++i) {  // host heartbeats: commands again
    r.rx(control(8, 0, (uint8_t)i));
    r.run_ms(100);
  }
  EXPECT_FALSE(r.mod.status & PA_FLAG_TIMEOUT);
  EXPECT_NEAR(r.mm_pos(), 30000 * 70.0 / 65536, 0.1);  // last counts: integrator vs stiction
}

// --- PID on the actuator model ---------------------------------------------------------------

// The paper's actuator: 50 rev/s at full duty, 2.5 mm pitch, 70 mm stroke, CPR 280. Stated
// goal: a 35 mm step is within +-0.05 mm after 0.45 s and stays there, overshoot < 0.5 mm,
// error after 1 s < 0.02 mm.
TEST(NanoPid, Step35mmSettlesWithin450msTo50um) {
  Rig r(0.4);
  r.enable_and_home();
  r.run_ms(300);  // settle at 0
  const long t0 = r.ms;
  r.rx(rig::setpoint(1, 32768));
  double peak = 0;
  long settled = -1;
  while (r.ms - t0 < 1500) {
    r.run_ms(1);
    double e = r.mm_pos() - 35.0;
    peak = std::max(peak, r.mm_pos());
    if (std::fabs(e) > 0.05)
      settled = -1;
    else if (settled < 0)
      settled = r.ms - t0;
    if (r.ms - t0 == 1000) {
      EXPECT_LT(std::fabs(e), 0.02);
    }
  }
  ASSERT_GE(settled, 0) << "never settled";
  EXPECT_LE(settled, 450);
  EXPECT_LT(peak - 35.0, 0.5);
  RecordProperty("settle_ms", (int)settled);
  std::printf("35 mm step: within 0.05 mm after %ld ms, overshoot %.3f mm\n", settled, peak - 35);
}

TEST(NanoPid, AntiWindupBoundsTheIntegratorWhileBlocked) {
  pa_pid p;
  pa_pid_init(&p, 320, 256, 6);
  for (int i = 0; i < 1000; ++i) pa_pid_update(&p, 5000, 0, 0, 0);  // saturated for 16 s
  int32_t saturated = p.integ;
  pa_pid_init(&p, 320, 256, 6);
  for (int i = 0; i < 1000; ++i) pa_pid_update(&p, 5000, 0, 0, 1);  // switch blocks "up"
  EXPECT_EQ(p.integ, 0) << "no growth while saturated";
  EXPECT_EQ(saturated, 0);
  // Small error, not saturated: the integrator works and removes a friction offset.
  pa_pid_init(&p, 320, 256, 6);
  int16_t u0 = pa_pid_update(&p, 10, 0, 0, 0);
  int16_t u = u0;
  for (int i = 0; i < 100; ++i) u = pa_pid_update(&p, 10, 0, 0, 0);
  EXPECT_GT(u, u0);
  EXPECT_LE(u, PA_PID_MAX);
}

TEST(NanoPid, OutputNeverExceedsFullDutyOrOverflows) {
  pa_pid p;
  pa_pid_init(&p, 65535, 65535, 65535);
  int32_t pos = 0;
  for (int i = 0; i < 200; ++i) {
    pos = (i % 2) ? -2000000 : 2000000;
    int16_t u = pa_pid_update(&p, -pos, pos, 0, 0);
    EXPECT_LE(u, 255);
    EXPECT_GE(u, -255);
  }
}

// --- EEPROM image, CAN setup -----------------------------------------------------------------

TEST(NanoEeprom, RoundTripAndEveryCorruptionIsCaught) {
  pa_nano_cfg c;
  pa_cfg_defaults(&c, 0x12345678u);
  c.node = 42;
  c.col = 3;
  c.cols_m1 = 3;
  uint8_t img[PA_CFG_SIZE];
  pa_cfg_pack(&c, img);
  pa_nano_cfg b;
  ASSERT_EQ(pa_cfg_unpack(img, &b), 0);
  EXPECT_EQ(b.uid, 0x12345678u);
  EXPECT_EQ(b.node, 42);
  EXPECT_EQ(b.stroke_um, 70000u);
  EXPECT_EQ(pa_cfg_counts_per_stroke(&b), 7840u);
  for (unsigned i = 0; i < PA_CFG_SIZE; ++i) {
    for (int bit = 0; bit < 8; ++bit) {
      uint8_t bad[PA_CFG_SIZE];
      std::copy(img, img + PA_CFG_SIZE, bad);
      bad[i] ^= (uint8_t)(1u << bit);
      EXPECT_EQ(pa_cfg_unpack(bad, &b), -1) << "byte " << i << " bit " << bit;
    }
  }
  uint8_t blank[PA_CFG_SIZE];
  std::fill(blank, blank + PA_CFG_SIZE, 0xFF);
  EXPECT_EQ(pa_cfg_unpack(blank, &b), -1);
}

TEST(NanoCan, BitTimingForEveryRateAndCrystal) {
  for (int xtal : {8, 16}) {
    for (int kbps : {125, 250, 500, 1000}) {
      pa_can_timing t{};
      int r = pa_can_timing_for((uint8_t)xtal, (uint16_t)kbps, &t);
      ASSERT_GE(r, 0) << xtal << " MHz " << kbps;
      // Decode the registers as the MCP2515 does.
      int brp = t.cnf1 & 0x3F, prseg = (t.cnf2 & 7) + 1, ps1 = ((t.cnf2 >> 3) & 7) + 1;
      int ps2 = (t.cnf3 & 7) + 1, sjw = (t.cnf1 >> 6) + 1;
      int tq = 1 + prseg + ps1 + ps2;
      EXPECT_EQ(xtal * 1000000 / (2 * (brp + 1) * tq), kbps * 1000) << xtal << "/" << kbps;
      EXPECT_TRUE(t.cnf2 & 0x80) << "BTLMODE: PS2 from CNF3";
      EXPECT_LE(sjw, ps2);
      EXPECT_GE(prseg + ps1, ps2);
      double sp = (1.0 + prseg + ps1) / tq;
      if (xtal == 8 && kbps == 1000) {
        EXPECT_EQ(r, 1) << "out of spec, and said so";
        EXPECT_EQ(tq, 4);
      } else {
        EXPECT_EQ(r, 0);
        EXPECT_GE(ps2, 2);
        EXPECT_GE(tq, 8);
        EXPECT_GE(sp, 0.75);
        EXPECT_LE(sp, 0.875);
      }
    }
  }
  pa_can_timing t{};
  EXPECT_EQ(pa_can_timing_for(16, 800, &t), -1);
  EXPECT_EQ(pa_can_timing_for(20, 500, &t), -1);
}

// The filters pass every identifier the core acts on for this node, and nothing addressed to
// another node (except e-stops, which the core ignores).
TEST(NanoCan, FiltersFollowTheFrameLayout) {
  for (int n : {1, 9, 126, 127}) {
    const uint8_t node = (uint8_t)n;
    pa_can_filters f;
    pa_can_filters_for(node, &f);
    for (uint16_t id = 0; id < 0x800; ++id) {
      uint8_t fc = PA_ID_FC(id), low = PA_ID_LOW(id);
      bool wanted = fc == PA_FC_ESTOP || fc == PA_FC_TERM ||
                    ((fc == PA_FC_CONTROL || fc == PA_FC_SETPOINT || fc == PA_FC_CONFIG) &&
                     (low == node || low == 0));
      bool extra_ok = fc == PA_FC_IDENT && (low == node || low == 0);  // mask overlap
      bool acc = pa_can_filters_accept(&f, id) != 0;
      if (wanted) {
        EXPECT_TRUE(acc) << std::hex << id << " node " << std::dec << n;
      } else if (!extra_ok) {
        EXPECT_FALSE(acc) << std::hex << id << " node " << std::dec << n;
      }
    }
  }
}
