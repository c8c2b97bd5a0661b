// The daemon over real LCM (UDP multicast, ttl=0) on the simulated bus: a plan reaches the bus
// with its stamps, and array_state's prediction (worked out off the sending path) is the final
// shape before the plan is out, and what the modules end at; a module's STATS frame reaches LCM.
#include <gtest/gtest.h>  // TEST, EXPECT_*, ASSERT_*
#include <unistd.h>       // getpid

#include <atomic>      // std::atomic
#include <chrono>      // std::chrono::milliseconds
#include <functional>  // std::function
#include <memory>      // std::unique_ptr
#include <mutex>       // std::mutex
#include <string>      // std::string
#include <thread>      // std::thread
#include <vector>      // std::vector

#include "daemon.hpp"                   // Daemon, PlanTrace
#include "manual_clock.hpp"             // testing_pa::ManualClock, wait_sim_wire_done
#include "pinarray/array_state_t.hpp"   // pinarray::array_state_t
#include "pinarray/command_t.hpp"       // pinarray::command_t
#include "pinarray/module_stats_t.hpp"  // pinarray::module_stats_t
#include "test_helpers.hpp"             // testing_pa::plan, item

using namespace pinarrayd;

namespace {

struct ArraySub {
  std::mutex mu;
  std::vector<pinarray::array_state_t> got;
  void on(const lcm::ReceiveBuffer*, const std::string&, const pinarray::array_state_t* a) {
    std::lock_guard<std::mutex> lk(mu);
    got.push_back(*a);
  }
  pinarray::array_state_t last() {
    std::lock_guard<std::mutex> lk(mu);
    return got.empty() ? pinarray::array_state_t{} : got.back();
  }
};

struct StatsSub {
  std::mutex mu;
  std::vector<pinarray::module_stats_t> got;
  void on(const lcm::ReceiveBuffer*, const std::string&, const pinarray::module_stats_t* s) {
    std::lock_guard<std::mutex> lk(mu);
    got.push_back(*s);
  }
  // The newest message from a node with at least min_rejects, or node -1.
  pinarray::module_stats_t from(int node, int min_rejects) {
    std::lock_guard<std::mutex> lk(mu);
    for (auto it = got.rbegin(); it != got.rend(); ++it) {
      if (it->node == node && it->rejects >= min_rejects) return *it;
    }
    pinarray::module_stats_t none{};
    none.node = -1;
    return none;
  }
};

constexpr int64_t kMs = 1000000;

// A daemon on the sim bus, its run() loop on a thread; on the system clock, or on a manual one
// (then the test moves time, and the destructor moves it until run() has returned).
struct Running {
  Config cfg;
  testing_pa::ManualClock* manual = nullptr;
  std::unique_ptr<Daemon> d;
  std::atomic<bool> stop{false};
  std::atomic<bool> finished{false};
  std::thread loop;
  explicit Running(int port_offset, testing_pa::ManualClock* clock = nullptr) : manual(clock) {
    cfg.bus = "sim";
    cfg.lcm_url =
        "udpm://239.255.76.67:" + std::to_string(21000 + (getpid() + port_offset) % 30000) +
        "?ttl=0";
    cfg.realtime = false;
    cfg.t_msg_s = 0.002;
    cfg.array_hz = 100;
    cfg.sim_tau_s = 0.005;
    EXPECT_EQ(finish_config(&cfg), "");
    d = clock ? std::make_unique<Daemon>(cfg, *clock) : std::make_unique<Daemon>(cfg);
  }
  std::string start() {
    const std::string e = d->start();
    if (e.empty()) {
      loop = std::thread([this] {
        d->run(stop);
        finished = true;
      });
    }
    return e;
  }
  ~Running() {
    stop = true;
    while (manual && loop.joinable() && !finished) manual->advance(25 * kMs);
    if (loop.joinable()) loop.join();
  }
};

bool wait_for(const std::function<bool()>& ok, int ms) {
  for (int i = 0; i < ms; ++i) {
    if (ok()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return ok();
}

pinarray::plan_t terms_plan(int n, int64_t id) {
  std::vector<pinarray::plan_item_t> items;
  for (int i = 0; i < n; ++i)
    items.push_back(
        testing_pa::item(PA_K_T_RBF, 0, {3000 + 500 * (i % 40), 8000 - 300 * (i % 20), 90, 70}));
  pinarray::plan_t p = testing_pa::plan(items, 0, true, id);
  p.t_msg_s = 0.01;  // 10 ms per frame: the plan takes a while to go out
  return p;
}

}  // namespace

TEST(Daemon, PlanOverLcmReachesTheBusWithItsStamps) {
  Running r(11);
  std::mutex mu;
  std::vector<PlanTrace> traces;
  r.d->set_plan_trace_hook([&](const PlanTrace& t) {
    std::lock_guard<std::mutex> lk(mu);
    traces.push_back(t);
  });
  ASSERT_EQ(r.start(), "");
  lcm::LCM pub(r.cfg.lcm_url);
  ASSERT_TRUE(pub.good());
  // The geometry frames go first; then a plan published over LCM reaches the bus.
  ASSERT_TRUE(wait_for([&] { return r.d->scheduler().counters().queue_depth == 0; }, 2000));
  pinarray::plan_t p = terms_plan(2, 42);
  pub.publish(r.cfg.prefix + "PLAN", &p);
  ASSERT_TRUE(wait_for([&] { return r.d->counters().last_plan_id == 42; }, 2000));
  std::lock_guard<std::mutex> lk(mu);
  ASSERT_EQ(traces.size(), 1u);
  const PlanTrace& t = traces[0];
  EXPECT_EQ(t.plan_id, 42);
  EXPECT_GT(t.kernel_rx_real_ns, 0) << "LCM's receive stamp";
  EXPECT_LE(t.handler_ns, t.validated_ns);
  EXPECT_LE(t.validated_ns, t.submitted_ns);
  EXPECT_LE(t.submitted_ns, t.sent_ns);
}

TEST(Daemon, PredictionIsTheFinalShapeBeforeThePlanIsOut) {
  testing_pa::ManualClock clock;
  Running r(23, &clock);
  ASSERT_EQ(r.start(), "");
  ArraySub sub;
  lcm::LCM lc(r.cfg.lcm_url);
  lc.subscribe(r.cfg.prefix + "ARRAY", &ArraySub::on, &sub);
  std::atomic<bool> done{false};
  std::thread rx([&] {
    while (!done) lc.handleTimeout(10);
  });
  // The newest array_state_t after moving the clock by dt: one published in its last array
  // period (array_hz 100 on the daemon's clock); LCM brings it in real time (a hang guard).
  auto array_after = [&](int64_t dt) {
    const int64_t due_us = (clock.real_ns() + dt - 10 * kMs) / 1000;
    clock.advance(dt);
    EXPECT_TRUE(wait_for([&] { return sub.last().utime >= due_us; }, 20000));
    return sub.last();
  };
  clock.advance(100 * kMs);  // the geometry frames
  ASSERT_EQ(r.d->scheduler().counters().queue_depth, 0);
  const std::vector<uint8_t> b = testing_pa::bytes(terms_plan(12, 7));  // 13 frames, 130 ms
  r.d->handle_plan_bytes(b.data(), b.size());
  // Two array periods later, most of the plan still queued: predicted is already final.
  const pinarray::array_state_t early = array_after(20 * kMs);
  EXPECT_EQ(r.d->scheduler().counters().plan_frames_sent, 3);
  ASSERT_EQ(r.d->scheduler().counters().queue_depth, 10) << "the plan is still going out";
  ASSERT_EQ(early.n, 16);
  // Sent out, and over the wire: the targets are what was predicted, bit for bit (the
  // prediction runs the same module core on the same frames).
  clock.advance(150 * kMs);
  ASSERT_EQ(r.d->scheduler().counters().plans_completed, 1);
  ASSERT_TRUE(testing_pa::wait_sim_wire_done(*r.d->sim()));
  const pinarray::array_state_t late = array_after(20 * kMs);
  ASSERT_EQ(late.n, 16);
  int differs = 0;
  for (int i = 0; i < 16; ++i) {
    EXPECT_EQ(late.predicted[i], early.predicted[i]) << "cell " << i;
    EXPECT_EQ(late.target[i], late.predicted[i]) << "cell " << i;
    if (early.target[i] != late.target[i]) ++differs;
  }
  EXPECT_GT(differs, 0) << "early on, the modules were not at the final shape yet";
  // A command sent after the plan lands in the prediction too: CLEAR -> the zero level.
  pinarray::command_t c{};
  c.version = pinarray::command_t::VERSION;
  c.layout_hash = static_cast<int32_t>(PA_LAYOUT_HASH);
  c.command = pinarray::command_t::CLEAR;
  std::vector<uint8_t> cb(static_cast<size_t>(c.getEncodedSize()));
  c.encode(cb.data(), 0, static_cast<int>(cb.size()));
  r.d->handle_command_bytes(cb.data(), cb.size());
  clock.advance(10 * kMs);
  ASSERT_TRUE(testing_pa::wait_sim_wire_done(*r.d->sim()));
  const pinarray::array_state_t cleared = array_after(20 * kMs);
  for (int i = 0; i < 16; ++i) {
    EXPECT_FLOAT_EQ(cleared.predicted[i], static_cast<float>(r.cfg.level)) << "cell " << i;
    EXPECT_EQ(cleared.target[i], cleared.predicted[i]) << "cell " << i;
  }
  done = true;
  rx.join();
}

TEST(Daemon, ModuleStatsFrameReachesLcm) {
  Running r(37);
  ASSERT_EQ(r.start(), "");
  StatsSub sub;
  lcm::LCM lc(r.cfg.lcm_url);
  ASSERT_TRUE(lc.good());
  lc.subscribe(r.cfg.prefix + "STATS", &StatsSub::on, &sub);
  std::atomic<bool> done{false};
  std::thread rx([&] {
    while (!done) lc.handleTimeout(10);
  });
  // Two frames node 1 cannot decode (CONTROL opcode 99). The simulated modules have no
  // acceptance filter and decode before they look at the node, so every module counts them.
  pa_frame bad{};
  bad.id = PA_ID(PA_FC_CONTROL, 1);
  bad.dlc = 8;
  bad.data[0] = 99;
  for (int i = 0; i < 2; ++i) {
    ASSERT_TRUE(wait_for([&] { return r.d->bus().try_send(bad) == SendResult::Ok; }, 1000));
  }
  // Heartbeats (and STATS right after) start 0.25 s in, then every second.
  const bool got =
      wait_for([&] { return sub.from(1, 2).node == 1 && sub.from(2, 2).node == 2; }, 3000);
  done = true;
  rx.join();
  ASSERT_TRUE(got) << "no STATS with the rejects from nodes 1 and 2";
  const pinarray::module_stats_t s1 = sub.from(1, 2), s2 = sub.from(2, 2);
  EXPECT_EQ(s1.rejects, 2);
  EXPECT_EQ(s2.rejects, 2);
  EXPECT_EQ(sub.from(1, 3).node, -1) << "more rejects than frames sent";
  for (const pinarray::module_stats_t& s : {s1, s2}) {
    EXPECT_GT(s.utime, 0);
    EXPECT_EQ(s.tec, 0);  // the simulated controller has no bus errors
    EXPECT_EQ(s.rec, 0);
    EXPECT_EQ(s.eflg, 0);
    EXPECT_EQ(s.rx_overflows, 0);
  }
  EXPECT_GE(r.d->counters().stats_published, 2);
}

// Over real LCM: a plan above plan_inline_bytes is validated on the plan worker, and a small plan
// published right after it (validated on the sending thread, or behind it on the worker while it
// is still there) is the one left running: the order they came is the order they are taken.
TEST(Daemon, ABigPlanGoesToTheWorkerAndASmallOneAfterItStillWins) {
  Running r(41);
  ASSERT_EQ(r.start(), "");
  lcm::LCM pub(r.cfg.lcm_url);
  ASSERT_TRUE(pub.good());
  ASSERT_TRUE(wait_for([&] { return r.d->scheduler().counters().queue_depth == 0; }, 2000));
  for (int round = 0; round < 5; ++round) {
    pinarray::plan_t big = terms_plan(600, 1000 + 2 * round);  // ~20 kB
    pinarray::plan_t small = terms_plan(1, 1001 + 2 * round);  // ~140 B
    ASSERT_GT(big.getEncodedSize(), r.cfg.plan_inline_bytes);
    ASSERT_LT(small.getEncodedSize(), r.cfg.plan_inline_bytes);
    const int64_t before = r.d->counters().plans_received;
    pub.publish(r.cfg.prefix + "PLAN", &big);
    pub.publish(r.cfg.prefix + "PLAN", &small);
    // Both handled (received, and nothing left on the worker), then the small one is current.
    ASSERT_TRUE(wait_for(
        [&] {
          return r.d->counters().plans_received == before + 2 &&
                 r.d->scheduler().counters().current_plan_id == small.plan_id;
        },
        20000))
        << "round " << round << ": current plan " << r.d->scheduler().counters().current_plan_id;
  }
  const DaemonCounters c = r.d->counters();
  EXPECT_GE(c.plans_offloaded, 5) << "every big plan went through the worker";
  EXPECT_EQ(c.plans_rejected, 0);
}

// A cancel published right after a big plan: the plan is not left running, whether the worker
// returned it before the cancel was handled (then it was cancelled) or after (then dropped as
// superseded).
TEST(Daemon, ACancelAfterABigPlanLeavesNothingRunning) {
  Running r(43);
  ASSERT_EQ(r.start(), "");
  lcm::LCM pub(r.cfg.lcm_url);
  ASSERT_TRUE(pub.good());
  ASSERT_TRUE(wait_for([&] { return r.d->scheduler().counters().queue_depth == 0; }, 2000));
  pinarray::command_t c{};
  c.version = pinarray::command_t::VERSION;
  c.layout_hash = static_cast<int32_t>(PA_LAYOUT_HASH);
  c.command = pinarray::command_t::CANCEL;
  for (int round = 0; round < 5; ++round) {
    pinarray::plan_t big = terms_plan(2000, 2000 + round);  // 20 s of frames at 10 ms
    const int64_t plans = r.d->counters().plans_received;
    const int64_t cmds = r.d->counters().commands_received;
    pub.publish(r.cfg.prefix + "PLAN", &big);
    pub.publish(r.cfg.prefix + "COMMAND", &c);
    ASSERT_TRUE(wait_for(
        [&] {
          const DaemonCounters d = r.d->counters();
          return d.plans_received == plans + 1 && d.commands_received == cmds + 1;
        },
        20000));
    // The plan was either submitted and then cancelled, or dropped when the worker returned
    // it; either way the queue empties, long before the plan's 20 s would be out.
    ASSERT_TRUE(wait_for(
        [&] {
          const DaemonCounters d = r.d->counters();
          const SchedulerCounters s = r.d->scheduler().counters();
          return d.plans_superseded + s.plans_started == round + 1 && s.queue_depth == 0;
        },
        10000))
        << "round " << round << ": " << r.d->scheduler().counters().queue_depth
        << " frames still queued";
  }
}
