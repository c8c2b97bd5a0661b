// A streamed plan end to end: PlanService (mp2d, mp at 64x64) -> LCM UDP multicast -> pinarrayd
// on its simulated bus. The modules show the planner's quantized prediction bit for bit, and
// the plan's first frame is on the bus before the planner has published its last part.
#include <gtest/gtest.h>  // TEST, EXPECT_*, ASSERT_*
#include <unistd.h>       // getpid

#include <algorithm>   // std::clamp
#include <atomic>      // std::atomic
#include <chrono>      // std::chrono::milliseconds
#include <functional>  // std::function
#include <memory>      // std::unique_ptr
#include <cstdio>      // std::printf
#include <mutex>       // std::mutex
#include <set>         // std::set
#include <string>      // std::string
#include <thread>      // std::thread
#include <vector>      // std::vector

#include "daemon.hpp"                     // Daemon
#include "pinarray/planners/plan_io.hpp"  // PlanService, from_lcm
#include "pinarray/planners/planner.hpp"  // plan
#include "pinarray/planners/shape.hpp"    // named_heights
#include "pinarray/shape_request_t.hpp"   // pinarray::shape_request_t

using namespace pinarrayd;
namespace pp = pinarray::planners;

namespace {

constexpr int kRows = 64, kCols = 64;
// One bus holds at most 127 nodes: this daemon has 110 modules of the 64 x 64 array (rows 32
// and 33, the middle), and every term is broadcast, so its modules see the whole plan.
constexpr int kFirstModule = 1 + 32 * kCols, kModules = 110;

struct Parts {
  std::mutex mu;
  std::vector<pinarray::plan_t> got;
  void on(const lcm::ReceiveBuffer*, const std::string&, const pinarray::plan_t* p) {
    std::lock_guard<std::mutex> lk(mu);
    got.push_back(*p);
  }
};

bool wait_for(const std::function<bool()>& ok, int ms) {
  for (int i = 0; i < ms; ++i) {
    if (ok()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return ok();
}

void stream_and_check(const char* method, int port_offset, int64_t id) {
  Config cfg;
  cfg.bus = "sim";
  cfg.lcm_url =
      "udpm://239.255.76.67:" + std::to_string(23000 + (getpid() + port_offset) % 30000) + "?ttl=0";
  cfg.realtime = false;
  cfg.t_msg_s = 0.0005;
  cfg.bitrate = 1000000;
  cfg.sim_tau_s = 0.005;
  cfg.layout = Layout::window(kRows, kCols, kFirstModule, kModules);
  ASSERT_EQ(finish_config(&cfg), "");
  Daemon d(cfg);
  ASSERT_EQ(d.start(), "");
  std::atomic<bool> stop{false};
  std::thread loop([&] { d.run(stop); });
  // Threads stop and join however the test ends (an ASSERT returns early).
  struct Join {
    std::atomic<bool>& flag;
    std::thread& t;
    ~Join() {
      flag = true;
      if (t.joinable()) t.join();
    }
  } join_loop{stop, loop};
  ASSERT_TRUE(wait_for([&] { return d.scheduler().counters().queue_depth == 0; }, 3000));

  lcm::LCM planner_lcm(cfg.lcm_url), watch_lcm(cfg.lcm_url);
  ASSERT_TRUE(planner_lcm.good() && watch_lcm.good());
  Parts parts;
  watch_lcm.subscribe(cfg.plan_channel_name(), &Parts::on, &parts);
  std::atomic<bool> done{false};
  std::thread rx([&] {
    while (!done) watch_lcm.handleTimeout(10);
  });
  Join join_rx{done, rx};
  pp::PlanService svc(planner_lcm, cfg.plan_channel_name(), "STREAM_E2E_SHAPE_UNUSED");

  pinarray::shape_request_t r;
  r.utime = 0;
  r.version = pinarray::shape_request_t::VERSION;
  r.request_id = id;
  r.rows = kRows;
  r.cols = kCols;
  r.num_heights = kRows * kCols;
  const Eigen::VectorXd z = pp::named_heights("parabola", kRows, kCols);
  r.heights.assign(z.data(), z.data() + z.size());
  r.normalization = pinarray::shape_request_t::NORM_PAPER;
  r.method = method;
  r.max_terms = 200;
  r.target_error = 0;
  r.display = pinarray::plan_t::DISPLAY_PROGRESSIVE;
  ASSERT_TRUE(svc.handle(r)) << svc.last_error();

  // What the modules must show: the same request planned again (plans are deterministic).
  const pp::Request q = pp::from_lcm(r);
  const pp::Plan want = pp::plan(q.shape, q.method, q.options);
  const int n = static_cast<int>(want.items.size());
  ASSERT_GE(n, 100) << "a plan of tens of ms (it may stop before 200 once nothing is left)";
  ASSERT_GE(svc.last_parts(), 3) << "a 64x64 plan of 200 terms takes several parts";

  ASSERT_TRUE(wait_for(
      [&] {
        std::lock_guard<std::mutex> lk(parts.mu);
        return !parts.got.empty() && !parts.got.back().more;
      },
      3000));
  int64_t last_part_utime = 0, first_part_utime = 0;
  {
    std::lock_guard<std::mutex> lk(parts.mu);
    ASSERT_EQ(static_cast<int>(parts.got.size()), svc.last_parts());
    int next = 0;
    for (const pinarray::plan_t& p : parts.got) {
      EXPECT_EQ(p.plan_id, id);
      EXPECT_EQ(p.first_item, next);
      next += p.num_items;
    }
    EXPECT_EQ(next, n);
    first_part_utime = parts.got.front().utime;
    last_part_utime = parts.got.back().utime;
  }
  // Every frame out (CLEAR + the items), the stream closed, the modules settled (tau 5 ms).
  ASSERT_TRUE(wait_for(
      [&] {
        const SchedulerCounters c = d.scheduler().counters();
        return c.plans_completed >= 1 && c.queue_depth == 0;
      },
      5000));
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const DaemonCounters dc = d.counters();
  EXPECT_EQ(dc.plans_rejected, 0) << dc.last_reject_reason;
  EXPECT_EQ(dc.stream_parts, svc.last_parts() - 1);
  EXPECT_EQ(dc.last_plan_id, id);
  // The first frame went to the bus while the planner was still planning: before its last
  // part (published once the last frame was chosen, tens of ms later at 64x64).
  EXPECT_GE(dc.last_plan_first_frame_utime, first_part_utime);
  EXPECT_LT(dc.last_plan_first_frame_utime, last_part_utime)
      << "first frame " << dc.last_plan_first_frame_utime << " us, last part " << last_part_utime
      << " us";
  EXPECT_EQ(d.scheduler().counters().plan_frames_sent, n + 1);  // CLEAR + the items

  // Bit for bit: every module's target is the planner's prediction (level + accumulator,
  // clamped to the stroke), as the whole-plan end-to-end check.
  const std::vector<SimModuleView> v = d.sim()->snapshot();
  ASSERT_EQ(static_cast<int>(v.size()), kModules);
  int checked = 0;
  std::set<double> distinct;  // the window shows a shape, not the flat level
  for (const SimModuleView& m : v) {
    distinct.insert(m.target);
    const size_t cell = static_cast<size_t>(m.y) * kCols + m.x;
    const int32_t t = std::clamp<int32_t>(32768 + want.displayed_hu[cell], 0, 65535);
    EXPECT_EQ(m.target, t / 65536.0) << "module (" << int(m.x) << ", " << int(m.y) << ")";
    ++checked;
  }
  EXPECT_EQ(checked, kModules);
  EXPECT_GT(distinct.size(), 20u);
  std::printf(
      "%s: %d frames in %d parts; first frame %.2f ms after part 0, last part %.2f ms "
      "after part 0\n",
      method, n, svc.last_parts(),
      static_cast<double>(dc.last_plan_first_frame_utime - first_part_utime) / 1e3,
      static_cast<double>(last_part_utime - first_part_utime) / 1e3);
}

}  // namespace

TEST(StreamE2E, Mp2dPlanStreamsToTheSimBusBitExactFirstFrameBeforeThePlanIsDone) {
  stream_and_check("mp2d", 31, 7001);
}

TEST(StreamE2E, MpPlanStreamsToTheSimBusBitExactFirstFrameBeforeThePlanIsDone) {
  stream_and_check("mp", 37, 7002);
}
