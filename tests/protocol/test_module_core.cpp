// Module core: accumulate, replace, progressive vs latched display, setpoint, e-stop, config.
#include <gtest/gtest.h>  // TEST, EXPECT_*

#include <vector>  // std::vector

#include "pinarray/module_core.h"  // pa_core, pa_core_handle, pa_core_target

namespace {

pa_frame frame(const pa_msg& m) {
  pa_frame fr{};
  EXPECT_EQ(PA_OK, pa_encode(&m, &fr, nullptr)) << pa_kind_name(m.kind);
  return fr;
}

pa_msg msg(uint8_t kind, uint8_t node = 0) {
  pa_msg m{};
  m.kind = kind;
  m.node = node;
  return m;
}

pa_msg rbf(int a, int w, int dx, int dy, bool replace = false) {
  pa_msg m = msg(PA_K_T_RBF);
  m.replace = replace;
  m.f[PA_T_RBF_A] = a;
  m.f[PA_T_RBF_W] = w;
  m.f[PA_T_RBF_DX] = dx;
  m.f[PA_T_RBF_DY] = dy;
  return m;
}

class Core : public ::testing::Test {
 protected:
  void SetUp() override {
    pa_core_init(&c, 0xC0FFEE, 5);
    pa_msg g = msg(PA_K_CFG_GEOMETRY, 5);
    g.f[PA_CFG_GEOMETRY_COL] = 1;
    g.f[PA_CFG_GEOMETRY_ROW] = 2;
    g.f[PA_CFG_GEOMETRY_COLS_M1] = 3;
    g.f[PA_CFG_GEOMETRY_ROWS_M1] = 3;
    g.f[PA_CFG_GEOMETRY_LEVEL] = 0x8000;
    ASSERT_NE(0, pa_core_handle(&c, &frames_.emplace_back(frame(g))) & PA_ACT_CONFIG);
    ASSERT_EQ(9, c.geom.n);  // raster index y * cols + x
  }
  pa_core c;
  std::vector<pa_frame> frames_;
};

TEST_F(Core, TermsAccumulateWhatPaEvalSays) {
  const pa_msg t1 = rbf(1000, 8192, 64, 128);  // centred on this module (1, 2), sigma 2
  const pa_msg t2 = rbf(-300, 4096, 0, 0);
  const pa_frame f1 = frame(t1), f2 = frame(t2);
  EXPECT_EQ(PA_ACT_TARGET, pa_core_handle(&c, &f1));
  EXPECT_EQ(pa_eval(&c.geom, &t1), c.acc);
  EXPECT_EQ(4000, c.acc);  // exact at the centre: 4 hu per amplitude unit
  pa_core_handle(&c, &f2);
  EXPECT_EQ(pa_eval(&c.geom, &t1) + pa_eval(&c.geom, &t2), c.acc);
  EXPECT_EQ(c.acc, c.shown);
  EXPECT_EQ(0x8000 + c.acc, pa_core_target(&c));
}

TEST_F(Core, ReplaceFlagStartsAFreshShape) {
  pa_core_handle(&c, &frames_.emplace_back(frame(rbf(1000, 8192, 64, 128))));
  const pa_msg t = rbf(500, 8192, 64, 128, true);
  pa_core_handle(&c, &frames_.emplace_back(frame(t)));
  EXPECT_EQ(2000, c.acc);
}

TEST_F(Core, LatchedPlanShowsNothingUntilLatch) {
  pa_msg clear = msg(PA_K_CTL_CLEAR);
  clear.f[PA_CTL_CLEAR_HOLD] = 1;
  pa_core_handle(&c, &frames_.emplace_back(frame(clear)));
  EXPECT_NE(0, c.flags & PA_FLAG_HOLD);
  EXPECT_EQ(0, pa_core_handle(&c, &frames_.emplace_back(frame(rbf(1000, 8192, 64, 128)))));
  EXPECT_EQ(4000, c.acc);
  EXPECT_EQ(0, c.shown);
  EXPECT_EQ(PA_ACT_TARGET, pa_core_handle(&c, &frames_.emplace_back(frame(msg(PA_K_CTL_LATCH)))));
  EXPECT_EQ(4000, c.shown);
  EXPECT_EQ(0, c.flags & PA_FLAG_HOLD);
}

TEST_F(Core, SetpointIsForItsNodeOnly) {
  pa_msg sp = msg(PA_K_SETPOINT, 6);
  sp.f[PA_SETPOINT_VALUE] = 12345;
  pa_core_handle(&c, &frames_.emplace_back(frame(sp)));
  EXPECT_EQ(0, c.acc);
  sp.node = 5;
  pa_core_handle(&c, &frames_.emplace_back(frame(sp)));
  EXPECT_EQ(12345, c.acc);
  EXPECT_EQ(0x8000 + 12345, pa_core_target(&c));
}

TEST_F(Core, TargetRespectsSoftLimits) {
  pa_msg lim = msg(PA_K_CFG_LIMITS, 5);
  lim.f[PA_CFG_LIMITS_MIN] = 1000;
  lim.f[PA_CFG_LIMITS_MAX] = 60000;
  pa_core_handle(&c, &frames_.emplace_back(frame(lim)));
  pa_msg sp = msg(PA_K_SETPOINT, 5);
  sp.f[PA_SETPOINT_VALUE] = 131072;
  pa_core_handle(&c, &frames_.emplace_back(frame(sp)));
  EXPECT_EQ(60000, pa_core_target(&c));
  sp.f[PA_SETPOINT_VALUE] = -131072;
  pa_core_handle(&c, &frames_.emplace_back(frame(sp)));
  EXPECT_EQ(1000, pa_core_target(&c));
}

TEST_F(Core, EstopFreezesTheDisplayUntilReset) {
  pa_core_handle(&c, &frames_.emplace_back(frame(msg(PA_K_CTL_ENABLE))));
  EXPECT_NE(0, c.flags & PA_FLAG_ENABLED);
  pa_frame es{};
  es.id = PA_ID(PA_FC_ESTOP, 0);
  es.dlc = 0;
  EXPECT_EQ(PA_ACT_MOTOR, pa_core_handle(&c, &es));
  EXPECT_NE(0, c.flags & PA_FLAG_ESTOP);
  EXPECT_EQ(0, c.flags & PA_FLAG_ENABLED);
  pa_core_handle(&c, &frames_.emplace_back(frame(msg(PA_K_CTL_ENABLE))));
  EXPECT_EQ(0, c.flags & PA_FLAG_ENABLED) << "enable must not override an e-stop";
  pa_core_handle(&c, &frames_.emplace_back(frame(rbf(1000, 8192, 64, 128))));
  EXPECT_EQ(0, c.shown);
  pa_core_handle(&c, &frames_.emplace_back(frame(msg(PA_K_CTL_ESTOP_RESET))));
  pa_core_handle(&c, &frames_.emplace_back(frame(msg(PA_K_CTL_ENABLE))));
  EXPECT_NE(0, c.flags & PA_FLAG_ENABLED);
}

TEST_F(Core, UndecodableFramesAreCountedAndChangeNothing) {
  pa_frame bad = frame(rbf(1000, 8192, 64, 128));
  bad.dlc = 6;
  const int32_t before = c.acc;
  EXPECT_EQ(0, pa_core_handle(&c, &bad));
  EXPECT_EQ(1, c.rejects);
  EXPECT_EQ(before, c.acc);
}

TEST_F(Core, AssignByUniqueId) {
  pa_msg as = msg(PA_K_CFG_ASSIGN, 0);
  as.f[PA_CFG_ASSIGN_UID] = 0x1234;  // someone else
  as.f[PA_CFG_ASSIGN_NODE] = 9;
  as.f[PA_CFG_ASSIGN_COL] = 3;
  as.f[PA_CFG_ASSIGN_ROW] = 0;
  pa_core_handle(&c, &frames_.emplace_back(frame(as)));
  EXPECT_EQ(5, c.node);
  as.f[PA_CFG_ASSIGN_UID] = 0xC0FFEE;
  pa_core_handle(&c, &frames_.emplace_back(frame(as)));
  EXPECT_EQ(9, c.node);
  EXPECT_EQ(3, c.geom.x);
  EXPECT_EQ(0, c.geom.y);
}

}  // namespace
