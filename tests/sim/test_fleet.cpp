// One pinarrayd per bus driven by one plan (the daemons backend): the paper's delays at scale.
#include <gtest/gtest.h>  // TEST, EXPECT_*

#include <unistd.h>  // geteuid

#include <cmath>   // std::fabs
#include <cstdio>  // std::printf

#include "pinarray/experiments/delay.hpp"  // run_delay_experiment, DelayOptions

using namespace pinarray::experiments;

namespace {
const DelayPoint* find(const DelayResult& r, SendMethod m, int n) {
  for (const DelayPoint& p : r.points) {
    if (p.method == m && p.n == n) return &p;
  }
  return nullptr;
}
}  // namespace

// Broadcast wave (paper Fig. 6(c)) on 1, 5 and 38 daemons: tau = T/4 within one PID period
// (16 ms) at every N, and flat: alpha < 0.05 up to 4,096 modules.
TEST(Daemons, BroadcastWaveStaysQuarterPeriodUpTo4096ModulesOn38Daemons) {
  DelayOptions o;
  o.kind = DelayKind::Wave;
  o.backend = Backend::Daemons;
  o.methods = {SendMethod::Broadcast};
  o.n_list = {16, 512, 4096};
  o.t_msg_s = {0.005};
  o.windows = 2;
  const DelayResult r = run_delay_experiment(o);
  for (int n : o.n_list) {
    const DelayPoint* p = find(r, SendMethod::Broadcast, n);
    ASSERT_NE(p, nullptr);
    ASSERT_TRUE(p->measured) << "N=" << n << ": " << p->note;
    EXPECT_NEAR(p->tau_s, 0.75, 0.016) << "N=" << n << " on " << p->buses << " daemons";
    EXPECT_EQ(p->late_starts, 0) << "N=" << n << ": the plan reached a daemon after its start";
  }
  EXPECT_EQ(find(r, SendMethod::Broadcast, 4096)->buses, 38);
  ASSERT_EQ(r.alpha.size(), 1u);
  EXPECT_LT(std::fabs(r.alpha[0].alpha), 0.05);
}

// A latched plan of 4,096 addressed setpoints over 38 daemons: every bus shows the new pattern
// at the one LATCH slot (first-to-last delay ~ 0), where the progressive sequential plan takes
// T_msg (N - 1) (within 5 %).
TEST(Daemons, LatchSwitchesAll38BusesTogether) {
  DelayOptions o;
  o.kind = DelayKind::Binary;
  o.backend = Backend::Daemons;
  o.methods = {SendMethod::Latched, SendMethod::Sequential};
  o.n_list = {4096};
  o.t_msg_s = {0.001};
  o.cycles = 1;
  const DelayResult r = run_delay_experiment(o);
  const DelayPoint* l = find(r, SendMethod::Latched, 4096);
  const DelayPoint* s = find(r, SendMethod::Sequential, 4096);
  ASSERT_TRUE(l && s);
  ASSERT_TRUE(l->measured) << l->note;
  ASSERT_TRUE(s->measured) << s->note;
  EXPECT_EQ(l->buses, 38);
  // FEEDBACK every 10 ms, crossings interpolated (about 0.5 ms), plus each daemon's wake-up
  // jitter on a loaded host: within 5 ms, a third of the modules' 16 ms PID period, where the
  // progressive plan's last module is 4 s behind the first.
  EXPECT_LT(std::fabs(l->tau_s), 0.005) << "latched first-to-last " << l->tau_s * 1e3 << " ms";
  EXPECT_EQ(l->late_starts, 0);
  EXPECT_NEAR(s->tau_s, 4.095, 0.05 * 4.095);
}

// Many Pis, not one: 10 daemons (1,024 modules) over 4 network namespaces joined by a bridge, the
// plan from a fifth (the planner's), LCM with ttl=1 across the bridge. The broadcast wave stays
// T/4 and a latched plan switches every namespace's buses at its one LATCH slot. The namespaces
// share this kernel's clock, so start_utime agrees exactly (docs/bench/sim.md: what NTP, chrony
// and PTP give between real hosts).
TEST(Daemons, AcrossFourNetworkNamespacesTheWaveStaysQuarterPeriodAndTheLatchIsOneSlot) {
  if (geteuid() != 0) GTEST_SKIP() << "needs root: network namespaces, veth, a bridge";
  DelayOptions w;
  w.kind = DelayKind::Wave;
  w.backend = Backend::Daemons;
  w.hosts = 4;
  w.methods = {SendMethod::Broadcast};
  w.n_list = {1024};
  w.t_msg_s = {0.005};
  w.windows = 2;
  const DelayResult rw = run_delay_experiment(w);
  const DelayPoint* p = find(rw, SendMethod::Broadcast, 1024);
  ASSERT_NE(p, nullptr);
  ASSERT_TRUE(p->measured) << p->note;
  EXPECT_EQ(p->buses, 10);
  EXPECT_NEAR(p->tau_s, 0.75, 0.016) << "on " << p->buses << " daemons in 4 namespaces";
  EXPECT_EQ(p->late_starts, 0);
  std::printf("namespaces: wave tau %.1f ms over %d daemons in 4 namespaces\n", p->tau_s * 1e3,
              p->buses);

  DelayOptions l;
  l.kind = DelayKind::Binary;
  l.backend = Backend::Daemons;
  l.hosts = 4;
  l.methods = {SendMethod::Latched};
  l.n_list = {1024};
  l.t_msg_s = {0.001};
  l.cycles = 1;
  const DelayResult rl = run_delay_experiment(l);
  const DelayPoint* q = find(rl, SendMethod::Latched, 1024);
  ASSERT_NE(q, nullptr);
  ASSERT_TRUE(q->measured) << q->note;
  EXPECT_EQ(q->buses, 10);
  EXPECT_LT(std::fabs(q->tau_s), 0.005) << "latched first-to-last " << q->tau_s * 1e3 << " ms";
  EXPECT_EQ(q->late_starts, 0);
  std::printf("namespaces: latched first-to-last %.2f ms over %d daemons in 4 namespaces\n",
              q->tau_s * 1e3, q->buses);
}
