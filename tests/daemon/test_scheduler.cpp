// Scheduler on the simulated bus: latest-wins plans, commands first, e-stop, restart, misses, and
// the event source (LCM's fd) handled on the sending thread.
#include <gtest/gtest.h>  // TEST, EXPECT_*
#include <unistd.h>       // pipe, read, write, close

#include <atomic>  // std::atomic
#include <mutex>   // std::mutex
#include <thread>  // std::this_thread::sleep_for
#include <vector>  // std::vector

#include "bus.hpp"           // mono_ns
#include "scheduler.hpp"     // Scheduler
#include "sim_bus.hpp"       // SimBus
#include "test_helpers.hpp"  // testing_pa::frame

using namespace pinarrayd;
using testing_pa::frame;

namespace {
struct Sent {
  pa_frame f;
  int64_t plan;
  int64_t t;
};
struct Rig {
  SimBus bus;
  Scheduler sched;
  std::mutex mu;
  std::vector<Sent> sent;
  explicit Rig(int64_t t_msg_ns, SchedMode mode = SchedMode::Periodic, int txq = 10)
      : bus(cfg(txq)), sched(bus, scfg(t_msg_ns, mode)) {
    sched.set_sent_hook([this](const pa_frame& f, int64_t id, int64_t t) {
      std::lock_guard<std::mutex> lk(mu);
      sent.push_back({f, id, t});
    });
    sched.start();
  }
  static SimConfig cfg(int txq) {
    SimConfig c;
    c.rows = c.cols = 2;
    c.modules = {{1, 0, 0}, {2, 1, 0}, {3, 0, 1}, {4, 1, 1}};
    c.heartbeat = false;
    c.txqueuelen = txq;
    return c;
  }
  static SchedulerConfig scfg(int64_t t, SchedMode m) {
    SchedulerConfig s;
    s.t_msg_ns = t;
    s.mode = m;
    s.realtime = false;
    return s;
  }
  std::vector<Sent> snapshot() {
    std::lock_guard<std::mutex> lk(mu);
    return sent;
  }
  bool wait_count(size_t n, int ms = 3000) {
    for (int i = 0; i < ms; ++i) {
      if (snapshot().size() >= n) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return false;
  }
};
Plan make_plan(int64_t id, int n, int base) {
  Plan p;
  p.id = id;
  for (int i = 0; i < n; ++i) p.frames.push_back(frame(PA_K_T_DCT1D, 0, {base + i, 1}));
  return p;
}
}  // namespace

TEST(Scheduler, LatestPlanReplacesTheRest) {
  Rig r(2000000);  // 2 ms
  r.sched.submit_plan(make_plan(1, 200, 0));
  ASSERT_TRUE(r.wait_count(10));
  r.sched.submit_plan(make_plan(2, 5, 1000));
  ASSERT_TRUE(r.wait_count(1));
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  const auto s = r.snapshot();
  // Plan 1's frames in order, then plan 2 complete; nothing of plan 1 after plan 2 began.
  size_t i = 0;
  while (i < s.size() && s[i].plan == 1) {
    EXPECT_EQ(s[i].f.data[0], static_cast<uint8_t>(i));
    ++i;
  }
  ASSERT_GE(i, 10u);
  ASSERT_LT(i, 200u);
  ASSERT_EQ(s.size() - i, 5u);
  for (size_t k = 0; k < 5; ++k)
    EXPECT_TRUE(
        testing_pa::same(s[i + k].f, frame(PA_K_T_DCT1D, 0, {1000 + static_cast<int>(k), 1})));
  EXPECT_EQ(r.sched.counters().plans_replaced, 1);
  EXPECT_EQ(r.sched.counters().current_plan_id, 2);
}

TEST(Scheduler, CommandsGoAheadOfThePlan) {
  Rig r(3000000);
  r.sched.submit_plan(make_plan(1, 50, 0));
  ASSERT_TRUE(r.wait_count(3));
  r.sched.submit_command(frame(PA_K_CTL_IDENTIFY, 0, {}));
  ASSERT_TRUE(r.wait_count(8));
  const auto s = r.snapshot();
  size_t cmd = 0;
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i].plan == 0) cmd = i;
  }
  ASSERT_GT(cmd, 2u);
  ASSERT_LT(cmd, 6u);  // within a frame or two of its arrival, not after the 50-frame plan
  EXPECT_EQ(s[cmd].f.id, PA_ID(PA_FC_CONTROL, 0));
}

TEST(Scheduler, EstopDropsPlanAndGoesOutAtOnce) {
  Rig r(20000000);  // 20 ms: the e-stop must not wait for the next slot
  r.sched.submit_plan(make_plan(1, 100, 0));
  ASSERT_TRUE(r.wait_count(2));
  const int64_t t0 = mono_ns();
  r.sched.estop(frame(PA_K_ESTOP, 0, {}));
  const auto s = r.snapshot();
  ASSERT_EQ(s.back().f.id, 0);
  EXPECT_LT(s.back().t - t0, 10000000);  // handed over well inside one T_msg
  std::this_thread::sleep_for(std::chrono::milliseconds(70));
  EXPECT_EQ(r.snapshot().size(), s.size()) << "nothing of the plan after the e-stop";
  for (const auto& m : r.bus.snapshot()) EXPECT_TRUE(m.flags & PA_FLAG_ESTOP);
}

TEST(Scheduler, StallIsCountedAsDeadlineMisses) {
  Rig r(5000000);
  r.sched.submit_plan(make_plan(1, 100, 0));
  ASSERT_TRUE(r.wait_count(3));
  r.sched.set_stall(true);
  const uint64_t p0 = r.sched.progress();
  std::this_thread::sleep_for(std::chrono::milliseconds(80));
  // At most the iteration in progress finishes (loop top + hand-off), then nothing.
  EXPECT_LE(r.sched.progress() - p0, 2u) << "a stalled sender makes no progress";
  const size_t before = r.snapshot().size();
  r.sched.set_stall(false);
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  EXPECT_GE(r.sched.counters().deadline_misses, 10);  // 80 ms at 5 ms: 16 slots, minus slack
  // Re-anchored, no catch-up burst: 30 ms at 5 ms is 6 or 7 frames, not the 16 missed ones.
  EXPECT_LE(r.snapshot().size() - before, 8u);
}

TEST(Scheduler, BusLimitedKeepsTheQueueFull) {
  Rig r(5000000, SchedMode::BusLimited, 4);
  r.sched.submit_plan(make_plan(1, 300, 0));
  ASSERT_TRUE(r.wait_count(300));
  ASSERT_TRUE(r.bus.flush(2000));
  const SimBusStats st = r.bus.stats();
  EXPECT_EQ(st.host_frames, 300);
  EXPECT_GT(r.bus.counters().enobufs, 0) << "the queue was full: the sender waited on it";
  EXPECT_EQ(r.sched.counters().plan_frames_sent, 300);
}

TEST(Scheduler, PerPlanPeriod) {
  Rig r(50000000);  // default 50 ms, the plan asks for 2 ms
  Plan p = make_plan(1, 20, 0);
  p.t_msg_ns = 2000000;
  r.sched.submit_plan(p);
  EXPECT_TRUE(r.wait_count(20, 300)) << "20 frames at 2 ms take 40 ms, not a second";
}

TEST(Scheduler, SharedStartAndSkippedSlotsKeepTheTimeline) {
  // Two buses, one plan: each scheduler sends only some slots, both anchored to one start.
  // Frame k must go at start + slot_k * T_msg on either bus (the split array's timeline).
  constexpr int64_t kT = 20000000;  // 20 ms: slots far apart next to a loaded host's jitter
  Rig a(kT), b(kT);
  Plan pa = make_plan(7, 4, 0), pb = make_plan(7, 3, 10);
  pa.slots = {0, 1, 4, 5};  // bus a skips slots 2, 3 (modules on bus b)
  pb.slots = {2, 3, 6};
  const int64_t start = mono_ns() + 50000000;  // 50 ms ahead
  pa.start_ns = pb.start_ns = start;
  a.sched.submit_plan(pa);
  b.sched.submit_plan(pb);
  ASSERT_TRUE(a.wait_count(4, 1000));
  ASSERT_TRUE(b.wait_count(3, 1000));
  const auto sa = a.snapshot(), sb = b.snapshot();
  // Not before its slot, and well within one period after it (the sleep is absolute).
  auto check = [&](const std::vector<Sent>& s, const std::vector<int32_t>& slots) {
    for (size_t i = 0; i < slots.size(); ++i) {
      const int64_t due = start + slots[i] * kT;
      EXPECT_GE(s[i].t, due) << "slot " << slots[i];
      EXPECT_LT(s[i].t - due, kT / 2) << "slot " << slots[i] << " late by " << s[i].t - due;
    }
  };
  check(sa, pa.slots);
  check(sb, pb.slots);
  EXPECT_EQ(a.sched.counters().late_starts, 0);
}

TEST(Scheduler, LateSharedStartGoesAtOnceThenCatchesUpAtHalfPeriods) {
  // The plan reached this daemon 40 ms after its shared start: it goes at once (counted), then
  // T_msg / 2 apart until it is back on the timeline the other buses keep, then T_msg apart.
  constexpr int64_t kT = 4000000;  // 4 ms
  Rig r(kT);
  Plan p = make_plan(3, 40, 0);
  p.start_ns = mono_ns() - 40000000;
  const int64_t t0 = mono_ns();
  r.sched.submit_plan(p);
  ASSERT_TRUE(r.wait_count(40, 2000));
  const auto s = r.snapshot();
  EXPECT_LT(s[0].t - t0, 20000000) << "a late plan must not wait for anything";
  // No burst: catching up, frames go T_msg / 2 apart (on the grid a late frame's successor
  // may follow it closer, but never two within half a period).
  for (size_t i = 2; i < s.size(); ++i) EXPECT_GE(s[i].t - s[i - 2].t, kT / 2) << i;
  // Back on the timeline well before the end (10 slots behind, half a period gained a frame).
  EXPECT_NEAR(static_cast<double>(s[39].t - (p.start_ns + 39 * kT)), 0.0, 3.0e6);
  EXPECT_EQ(r.sched.counters().late_starts, 1);
  EXPECT_GE(r.sched.counters().catch_up_frames, 15);
}

TEST(Scheduler, NewPlanEndsTheWaitForAFutureStart) {
  Rig r(2000000);
  Plan far = make_plan(1, 1, 0);
  far.start_ns = mono_ns() + 5000000000LL;  // 5 s ahead
  r.sched.submit_plan(far);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(r.snapshot().size(), 0u);
  const int64_t t0 = mono_ns();
  r.sched.submit_plan(make_plan(2, 1, 5));  // latest wins, at once
  ASSERT_TRUE(r.wait_count(1, 500));
  EXPECT_EQ(r.snapshot()[0].plan, 2);
  EXPECT_LT(r.snapshot()[0].t - t0, 5000000);
}

namespace {
// A pipe stands in for LCM's file descriptor in the event-source tests.
struct Pipe {
  int r = -1, w = -1;
  Pipe() {
    int fd[2];
    if (pipe(fd) == 0) {
      r = fd[0];
      w = fd[1];
    }
  }
  ~Pipe() {
    if (r >= 0) close(r);
    if (w >= 0) close(w);
  }
};
}  // namespace

TEST(Scheduler, EventSourceIsHandledOnTheSendingThread) {
  Pipe p;
  ASSERT_GE(p.r, 0);
  SimBus bus(Rig::cfg(10));
  Scheduler s(bus, Rig::scfg(2000000, SchedMode::Periodic));
  std::mutex mu;
  std::vector<std::thread::id> senders;
  std::thread::id handler;
  int calls = 0;
  s.set_sent_hook([&](const pa_frame&, int64_t, int64_t) {
    std::lock_guard<std::mutex> lk(mu);
    senders.push_back(std::this_thread::get_id());
  });
  s.set_event_source(p.r, [&] {
    char c = 0;
    if (read(p.r, &c, 1) != 1) return false;
    {
      std::lock_guard<std::mutex> lk(mu);
      handler = std::this_thread::get_id();
      ++calls;
    }
    s.submit_plan(make_plan(7, 3, c));
    return true;
  });
  s.start();
  ASSERT_EQ(write(p.w, "\x05", 1), 1);
  for (int i = 0; i < 2000 && s.counters().plan_frames_sent < 3; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  s.stop(false);
  std::lock_guard<std::mutex> lk(mu);
  EXPECT_EQ(calls, 1);
  ASSERT_EQ(senders.size(), 3u) << "the plan the handler submitted went out";
  EXPECT_NE(handler, std::this_thread::get_id());
  for (const std::thread::id& t : senders) EXPECT_EQ(t, handler) << "handled where it is sent";
}

TEST(Scheduler, MessageWhileStreamingKeepsTheDeadlines) {
  // A message that wakes the sender between frames must not make it send early: the newer plan
  // takes the next slot of the same absolute grid (latest wins, no frame closer than T_msg).
  Pipe p;
  ASSERT_GE(p.r, 0);
  const int64_t T = 10000000;  // 10 ms
  SimBus bus(Rig::cfg(10));
  Scheduler s(bus, Rig::scfg(T, SchedMode::Periodic));
  std::mutex mu;
  std::vector<Sent> sent;
  s.set_sent_hook([&](const pa_frame& f, int64_t id, int64_t t) {
    std::lock_guard<std::mutex> lk(mu);
    sent.push_back({f, id, t});
  });
  s.set_event_source(p.r, [&] {
    char c = 0;
    if (read(p.r, &c, 1) != 1) return false;
    s.submit_plan(make_plan(2, 3, 100));
    return true;
  });
  s.start();
  s.submit_plan(make_plan(1, 50, 0));
  for (int i = 0; i < 2000 && s.counters().plan_frames_sent < 3; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  std::this_thread::sleep_for(std::chrono::milliseconds(3));  // between two deadlines
  ASSERT_EQ(write(p.w, "x", 1), 1);
  for (int i = 0; i < 2000 && s.counters().plans_completed < 1; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  const SchedulerCounters c = s.counters();
  s.stop(false);
  std::lock_guard<std::mutex> lk(mu);
  size_t first2 = 0;
  while (first2 < sent.size() && sent[first2].plan == 1) ++first2;
  ASSERT_GE(first2, 3u);
  ASSERT_EQ(sent.size() - first2, 3u) << "plan 2 whole, nothing of plan 1 after it";
  for (size_t k = 1; k < sent.size(); ++k) {
    // Absolute deadlines t0 + k T (re-anchored only after a counted miss): never early.
    EXPECT_GE(sent[k].t - sent[0].t, static_cast<int64_t>(k) * T - 200000) << "frame " << k;
  }
  if (c.deadline_misses == 0) {
    EXPECT_LT(sent[first2].t - sent[first2 - 1].t, 2 * T) << "plan 2 took the next slot";
  }
}

TEST(Scheduler, BrokenEventSourceIsDropped) {
  // A source that keeps reporting readable but fails must not spin the (realtime) thread.
  Pipe p;
  ASSERT_GE(p.r, 0);
  close(p.w);  // the read end is at EOF: readable forever
  p.w = -1;
  SimBus bus(Rig::cfg(10));
  Scheduler s(bus, Rig::scfg(2000000, SchedMode::Periodic));
  std::atomic<int> calls{0};
  s.set_event_source(p.r, [&] {
    ++calls;
    return false;
  });
  s.start();
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  s.submit_plan(make_plan(1, 2, 0));  // other threads still reach it
  for (int i = 0; i < 2000 && s.counters().plan_frames_sent < 2; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  EXPECT_EQ(s.counters().plan_frames_sent, 2);
  s.stop(false);
  EXPECT_EQ(calls.load(), 1);
}
