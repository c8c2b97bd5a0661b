// Streamed plans over a lossy network: the planner's PlanStreamer and pinarrayd (sim bus) over
// real LCM multicast in a network namespace of this test's own, where nftables drops 5 % of
// every UDP datagram at random (parts and receipts alike). Every stream must complete, its
// frames in order and exact, with no stream timeout; the resends are counted, and the frames'
// worst stall beyond T_msg is printed next to the same streams without loss (not asserted: real
// time is measured, not bounded, in a gating test).
#include <gtest/gtest.h>  // TEST, EXPECT_*, ASSERT_*, GTEST_SKIP
#include <sched.h>        // unshare, CLONE_NEWNET
#include <unistd.h>       // geteuid

#include <algorithm>  // std::max
#include <atomic>     // std::atomic
#include <chrono>     // std::chrono::milliseconds, steady_clock
#include <cstdio>     // std::printf
#include <cstdlib>    // std::system
#include <cerrno>     // errno
#include <cstring>    // std::memcmp, std::strerror, std::strstr
#include <mutex>      // std::mutex
#include <string>     // std::string
#include <thread>     // std::thread
#include <vector>     // std::vector

#include "daemon.hpp"                     // Daemon
#include "pinarray/planners/plan_io.hpp"  // PlanStreamer, to_lcm
#include "plan_validate.hpp"              // validate_plan

using namespace pinarrayd;
namespace pp = pinarray::planners;

namespace {

std::string g_netns_error;  // empty: this process runs in its own network namespace

constexpr int kPort = 7667;
constexpr double kTmsg = 0.002;

bool sh(const std::string& cmd) {
  return std::system((cmd + " >/dev/null 2>&1").c_str()) == 0;
}

// Drop `percent` % of the UDP datagrams to the LCM port (0: remove the rule).
bool set_loss(int percent) {
  (void)sh("nft delete table inet pa_loss");
  if (percent == 0) return true;
  return sh("nft add table inet pa_loss") &&
         sh("nft add chain inet pa_loss in '{ type filter hook input priority 0; }'") &&
         sh("nft add rule inet pa_loss in udp dport " + std::to_string(kPort) +
            " numgen random mod 100 '<' " + std::to_string(percent) + " counter drop");
}

// Datagrams the rule dropped so far.
long dropped() {
  FILE* f = popen("nft list table inet pa_loss 2>/dev/null", "r");
  if (!f) return -1;
  char line[512];
  long n = 0;
  while (std::fgets(line, sizeof(line), f)) {
    const char* p = std::strstr(line, "packets ");
    if (p) n = std::atol(p + 8);
  }
  pclose(f);
  return n;
}

pa_msg term(int plan, int i) {
  pa_msg m{};
  m.kind = PA_K_T_RBF;
  m.f[0] = 1000 + 97 * ((plan * 31 + i) % 200);
  m.f[1] = 6000 + 13 * (i % 300);
  m.f[2] = 40 + i % 50;
  m.f[3] = 30 + (plan + i) % 60;
  return m;
}

struct Sent {
  int64_t plan_id;
  pa_frame f;
  int64_t t_ns;
};

struct Result {
  int resends = 0;
  int unconfirmed = 0;
  double worst_stall_ms = 0;  // max over streams of (frame interval - T_msg)
  long dropped = 0;
};

// Stream `plans` plans of `frames` terms, a frame every `gap_us` on the planner's side (parts
// go out every 1 ms), one after another, and check every frame on the bus.
Result run_streams(int plans, int frames, int gap_us, int loss) {
  Result res;
  Config cfg;
  cfg.bus = "sim";
  cfg.lcm_url = "udpm://239.255.76.67:" + std::to_string(kPort) + "?ttl=0";
  cfg.realtime = false;
  cfg.t_msg_s = kTmsg;
  cfg.bitrate = 1000000;
  cfg.array_hz = 0;
  cfg.send_geometry = false;
  EXPECT_EQ(finish_config(&cfg), "");
  Daemon d(cfg);
  std::mutex mu;
  std::vector<Sent> sent;
  d.set_extra_sent_hook([&](const pa_frame& f, int64_t id, int64_t t) {
    std::lock_guard<std::mutex> lk(mu);
    sent.push_back({id, f, t});
  });
  EXPECT_EQ(d.start(), "");
  std::atomic<bool> stop{false};
  std::thread loop([&] { d.run(stop); });
  EXPECT_TRUE(set_loss(loss));
  lcm::LCM pub(cfg.lcm_url), acks(cfg.lcm_url);
  EXPECT_TRUE(pub.good() && acks.good());
  std::vector<std::vector<pa_frame>> want(static_cast<size_t>(plans));
  for (int k = 0; k < plans; ++k) {
    pp::PlanStreamer st(pub, cfg.plan_channel_name(), 500 + k,
                        pinarray::plan_t::DISPLAY_PROGRESSIVE, "loss test", 4, 4, &acks);
    pp::Plan whole;
    whole.method = pp::Method::Rbf;
    whole.rows = whole.cols = 4;
    for (int i = 0; i < frames; ++i) {
      whole.items.push_back(term(k, i));
      st.frame(whole.items.back());
      std::this_thread::sleep_for(std::chrono::microseconds(gap_us));
    }
    st.finish();
    res.resends += st.resends();
    if (!st.confirmed()) ++res.unconfirmed;
    const PlanResult r = validate_plan(
        pp::to_lcm(whole, 500 + k, pinarray::plan_t::DISPLAY_PROGRESSIVE, "loss test"), cfg.layout);
    EXPECT_TRUE(r.ok) << r.reason;
    want[static_cast<size_t>(k)] = r.plan.frames;
    // The next stream replaces this one: wait until this one's frames are out (hang guard).
    for (int i = 0; i < 20000 && d.scheduler().counters().queue_depth > 0; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  res.dropped = dropped();
  EXPECT_TRUE(set_loss(0));
  stop = true;
  loop.join();
  const DaemonCounters c = d.counters();
  EXPECT_EQ(c.streams_timed_out, 0) << "a lost part waited for the stream timeout";
  // With loss, a part whose stream's first part was lost is rejected (and asked for again).
  if (loss == 0) {
    EXPECT_EQ(c.plans_rejected, 0) << c.last_reject_reason;
  }
  std::lock_guard<std::mutex> lk(mu);
  for (int k = 0; k < plans; ++k) {
    std::vector<const Sent*> got;
    for (const Sent& s : sent)
      if (s.plan_id == 500 + k) got.push_back(&s);
    const std::vector<pa_frame>& w = want[static_cast<size_t>(k)];
    EXPECT_EQ(got.size(), w.size()) << "plan " << 500 + k;
    for (size_t i = 0; i < std::min(got.size(), w.size()); ++i) {
      EXPECT_TRUE(got[i]->f.id == w[i].id && got[i]->f.dlc == w[i].dlc &&
                  std::memcmp(got[i]->f.data, w[i].data, 8) == 0)
          << "plan " << 500 + k << " frame " << i << ": not the plan's, or out of order";
    }
    for (size_t i = 1; i < got.size(); ++i) {
      const double stall = static_cast<double>(got[i]->t_ns - got[i - 1]->t_ns) / 1e6 - kTmsg * 1e3;
      res.worst_stall_ms = std::max(res.worst_stall_ms, stall);
    }
  }
  return res;
}

}  // namespace

// The planner ahead of the bus (the usual case: parts come faster than frames go), then one
// that keeps the daemon's queue nearly dry, so a lost part shows as a stall if it is not resent.
TEST(StreamLoss, EveryStreamCompletesInOrderWithFivePercentOfDatagramsDropped) {
  if (!g_netns_error.empty()) GTEST_SKIP() << g_netns_error;
  for (const int gap_us : {300, 2500}) {
    const Result ref = run_streams(4, 60, gap_us, 0);
    const Result lossy = run_streams(12, 60, gap_us, 5);
    std::printf(
        "stream loss, a frame every %d us at the planner, T_msg %.0f ms: 5 %% loss: %ld "
        "datagrams dropped, %d parts resent, %d streams unconfirmed, worst stall beyond T_msg "
        "%.2f ms; no loss: %d resent, worst stall %.2f ms\n",
        gap_us, kTmsg * 1e3, lossy.dropped, lossy.resends, lossy.unconfirmed, lossy.worst_stall_ms,
        ref.resends, ref.worst_stall_ms);
    // Issue #15's goal, measured here and stated, not asserted (wall clock): a loss adds at most
    // 2 T_msg to the worst stall the same streams have without loss.
    std::printf(
        "stream loss, a frame every %d us: worst stall with loss - without %.2f ms; goal "
        "<= 2 T_msg = %.0f ms: %s\n",
        gap_us, lossy.worst_stall_ms - ref.worst_stall_ms, 2 * kTmsg * 1e3,
        lossy.worst_stall_ms - ref.worst_stall_ms <= 2 * kTmsg * 1e3 ? "met" : "NOT met");
    EXPECT_GT(lossy.dropped, 0) << "the loss rule dropped nothing: the test shows nothing";
    EXPECT_GT(lossy.resends, 0);
    EXPECT_EQ(lossy.unconfirmed, 0) << "a streamer gave up waiting for the daemon's receipt";
    EXPECT_EQ(ref.dropped, 0);
  }
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  // Before any thread: the namespace is this process's alone and goes with it.
  if (geteuid() != 0) {
    g_netns_error = "needs root (a network namespace of its own and nftables)";
  } else if (unshare(CLONE_NEWNET) != 0) {
    g_netns_error = std::string("unshare(CLONE_NEWNET): ") + std::strerror(errno);
  } else if (!sh("ip link set lo up") || !sh("ip link set lo multicast on") ||
             !sh("ip route add 224.0.0.0/4 dev lo")) {
    g_netns_error = "could not bring up lo with a multicast route in the new namespace";
  } else if (!set_loss(5) || !set_loss(0)) {
    g_netns_error =
        "nft could not add the loss rule (nftables installed? nf_tables in the kernel?)";
  }
  return RUN_ALL_TESTS();
}
