// Scheduler logic on a manual clock: latest-wins plans, commands first, e-stop, misses after a
// stall, per-plan periods, shared starts and skipped slots, catch-up after a late start, stream
// underruns, and the event source (LCM's fd) handled on the sending thread. Every deadline is
// exact: the clock moves only when the sending thread waits, so a loaded host changes nothing.
#include <gtest/gtest.h>  // TEST, EXPECT_*
#include <unistd.h>       // pipe, read, write, close

#include <atomic>  // std::atomic
#include <chrono>  // std::chrono::milliseconds
#include <mutex>   // std::mutex
#include <thread>  // std::this_thread::get_id
#include <vector>  // std::vector

#include "bus.hpp"           // Bus, SendResult
#include "manual_clock.hpp"  // testing_pa::ManualClock
#include "scheduler.hpp"     // Scheduler
#include "sim_bus.hpp"       // SimBus
#include "test_helpers.hpp"  // testing_pa::frame, same

using namespace pinarrayd;
using testing_pa::frame;
using testing_pa::ManualClock;

namespace {
constexpr int64_t kMs = 1000000;

// A bus that takes every frame at once: the unit under test is the scheduler alone.
class TakeAllBus : public Bus {
 public:
  std::string name() const override { return "take-all"; }
  SendResult try_send(const pa_frame& f) override {
    std::lock_guard<std::mutex> lk(mu_);
    frames_.push_back(f);
    ++c_.tx_frames;
    return SendResult::Ok;
  }
  bool wait_writable(int64_t) override { return true; }
  bool receive(RxFrame*, int) override { return false; }
  bool reopen() override { return true; }
  bool flush(int) override { return true; }
  BusState state() const override { return BusState::Ok; }
  BusCounters counters() const override {
    std::lock_guard<std::mutex> lk(mu_);
    return c_;
  }
  std::vector<pa_frame> frames() const {
    std::lock_guard<std::mutex> lk(mu_);
    return frames_;
  }

 private:
  mutable std::mutex mu_;
  std::vector<pa_frame> frames_;
  BusCounters c_;
};

struct Sent {
  pa_frame f;
  int64_t plan;
  int64_t t;
};

SchedulerConfig scfg(int64_t t, SchedMode m = SchedMode::Periodic) {
  SchedulerConfig s;
  s.t_msg_ns = t;
  s.mode = m;
  s.realtime = false;
  return s;
}

// A scheduler on the take-all bus and a manual clock, every hand-off recorded.
struct Rig {
  ManualClock& clock;
  TakeAllBus bus;
  Scheduler sched;
  std::mutex mu;
  std::vector<Sent> sent;
  Rig(ManualClock& c, int64_t t_msg_ns, bool start = true)
      : clock(c), sched(bus, scfg(t_msg_ns), c) {
    sched.set_sent_hook([this](const pa_frame& f, int64_t id, int64_t t) {
      std::lock_guard<std::mutex> lk(mu);
      sent.push_back({f, id, t});
    });
    if (start) {
      sched.start();
      clock.settle();  // idle, waiting for work
    }
  }
  std::vector<Sent> snapshot() {
    std::lock_guard<std::mutex> lk(mu);
    return sent;
  }
};

Plan make_plan(int64_t id, int n, int base) {
  Plan p;
  p.id = id;
  for (int i = 0; i < n; ++i) p.frames.push_back(frame(PA_K_T_DCT1D, 0, {base + i, 1}));
  return p;
}
}  // namespace

TEST(Scheduler, FramesGoOnAnAbsoluteGridFromTheFirst) {
  ManualClock clock;
  Rig r(clock, 2 * kMs);
  const int64_t t0 = clock.mono_ns();
  r.sched.submit_plan(make_plan(1, 30, 0));
  clock.run_until(t0 + 100 * kMs);
  const auto s = r.snapshot();
  ASSERT_EQ(s.size(), 30u);
  for (size_t k = 0; k < s.size(); ++k) {
    EXPECT_EQ(s[k].t, t0 + static_cast<int64_t>(k) * 2 * kMs) << k;  // at once, then on the grid
    EXPECT_TRUE(testing_pa::same(s[k].f, frame(PA_K_T_DCT1D, 0, {static_cast<int>(k), 1})));
  }
  const SchedulerCounters c = r.sched.counters();
  EXPECT_EQ(c.deadline_misses, 0);
  EXPECT_EQ(c.plans_completed, 1);
  const PeriodStats ps = r.sched.period_stats();
  EXPECT_EQ(ps.samples, 29u);
  EXPECT_EQ(ps.max_us, 2000.0);
  // After idle for longer than a period, the next plan's first frame goes at once.
  const int64_t t1 = clock.mono_ns();
  r.sched.submit_plan(make_plan(2, 1, 0));
  clock.settle();
  ASSERT_EQ(r.snapshot().size(), 31u);
  EXPECT_EQ(r.snapshot().back().t, t1);
}

TEST(Scheduler, LatestPlanReplacesTheRest) {
  ManualClock clock;
  const int64_t T = 2 * kMs;
  Rig r(clock, T);
  const int64_t t0 = clock.mono_ns();
  r.sched.submit_plan(make_plan(1, 200, 0));
  clock.run_until(t0 + 9 * T);  // frames 0..9 of plan 1
  r.sched.submit_plan(make_plan(2, 5, 1000));
  clock.run_until(t0 + 60 * T);
  const auto s = r.snapshot();
  ASSERT_EQ(s.size(), 15u) << "10 of plan 1, then plan 2 whole, nothing of plan 1 after it";
  for (size_t k = 0; k < 10; ++k) {
    EXPECT_EQ(s[k].plan, 1);
    EXPECT_EQ(s[k].f.data[0], static_cast<uint8_t>(k));
  }
  for (size_t k = 0; k < 5; ++k) {
    EXPECT_EQ(s[10 + k].plan, 2);
    EXPECT_TRUE(
        testing_pa::same(s[10 + k].f, frame(PA_K_T_DCT1D, 0, {1000 + static_cast<int>(k), 1})));
  }
  for (size_t k = 0; k < s.size(); ++k)
    EXPECT_EQ(s[k].t, t0 + static_cast<int64_t>(k) * T) << "the new plan takes the next slot";
  EXPECT_EQ(r.sched.counters().plans_replaced, 1);
  EXPECT_EQ(r.sched.counters().current_plan_id, 2);
}

TEST(Scheduler, CommandsGoAheadOfThePlan) {
  ManualClock clock;
  const int64_t T = 3 * kMs;
  Rig r(clock, T);
  const int64_t t0 = clock.mono_ns();
  r.sched.submit_plan(make_plan(1, 50, 0));
  clock.run_until(t0 + 2 * T + kMs);  // frames 0, 1, 2 sent
  r.sched.submit_command(frame(PA_K_CTL_IDENTIFY, 0, {}));
  clock.run_until(t0 + 6 * T);
  const auto s = r.snapshot();
  ASSERT_EQ(s.size(), 7u);
  EXPECT_EQ(s[3].plan, 0) << "the command takes the next slot";
  EXPECT_EQ(s[3].f.id, PA_ID(PA_FC_CONTROL, 0));
  EXPECT_EQ(s[3].t, t0 + 3 * T);
  for (size_t k = 4; k < s.size(); ++k) {
    EXPECT_EQ(s[k].plan, 1);
    EXPECT_EQ(s[k].f.data[0], static_cast<uint8_t>(k - 1)) << "the plan goes on after it";
    EXPECT_EQ(s[k].t, t0 + static_cast<int64_t>(k) * T);
  }
}

TEST(Scheduler, EstopDropsPlanAndGoesOutAtOnce) {
  ManualClock clock;
  const int64_t T = 20 * kMs;
  Rig r(clock, T);
  const int64_t t0 = clock.mono_ns();
  r.sched.submit_plan(make_plan(1, 100, 0));
  clock.run_until(t0 + T + 5 * kMs);  // frames 0 and 1, between slots
  const int64_t t_stop = clock.mono_ns();
  r.sched.estop(frame(PA_K_ESTOP, 0, {}));
  auto s = r.snapshot();
  ASSERT_EQ(s.size(), 3u);
  EXPECT_EQ(s.back().f.id, 0);
  EXPECT_EQ(s.back().t, t_stop) << "handed over from the caller, not at the next slot";
  clock.run_until(t0 + 10 * T);
  EXPECT_EQ(r.snapshot().size(), 3u) << "nothing of the plan after the e-stop";
  EXPECT_EQ(r.sched.counters().queue_depth, 0);
}

TEST(Scheduler, StallIsCountedAsDeadlineMissesAndReanchors) {
  ManualClock clock;
  const int64_t T = 5 * kMs;
  Rig r(clock, T);
  const int64_t t0 = clock.mono_ns();
  r.sched.submit_plan(make_plan(1, 100, 0));
  clock.run_until(t0 + 2 * T + kMs);  // frames 0, 1, 2
  r.sched.set_stall(true);
  clock.run_until(t0 + 3 * T);  // the frame the loop already waited for still goes
  const uint64_t p0 = r.sched.progress();
  clock.run_until(t0 + 3 * T + 80 * kMs);
  EXPECT_EQ(r.sched.progress(), p0) << "a stalled sender makes no progress";
  ASSERT_EQ(r.snapshot().size(), 4u) << "and sends nothing";
  r.sched.set_stall(false);
  clock.run_until(t0 + 3 * T + 120 * kMs);
  const auto s = r.snapshot();
  ASSERT_GE(s.size(), 6u);
  const int64_t due = t0 + 4 * T;  // frame 4's slot, passed during the stall
  ASSERT_GE(s[4].t, t0 + 3 * T + 80 * kMs);
  EXPECT_EQ(r.sched.counters().deadline_misses, (s[4].t - due) / T) << "every lost slot counted";
  // Re-anchored on the late frame: T apart from there, no burst to catch the lost slots up.
  for (size_t k = 5; k < s.size(); ++k) EXPECT_EQ(s[k].t - s[k - 1].t, T) << k;
}

TEST(Scheduler, BusLimitedKeepsTheQueueFull) {
  // Real time on the simulated bus: at line rate the scheduler's pace is the bus's (counts only;
  // the wait is a hang guard, 300 frames take ~70 ms at 500 kbit/s).
  SimConfig c;
  c.rows = c.cols = 2;
  c.modules = {{1, 0, 0}, {2, 1, 0}, {3, 0, 1}, {4, 1, 1}};
  c.heartbeat = false;
  c.txqueuelen = 4;
  SimBus bus(c);
  Scheduler s(bus, scfg(5 * kMs, SchedMode::BusLimited));
  s.start();
  s.submit_plan(make_plan(1, 300, 0));
  for (int i = 0; i < 60000 && s.counters().plan_frames_sent < 300; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  ASSERT_EQ(s.counters().plan_frames_sent, 300);
  ASSERT_TRUE(bus.flush(60000));
  EXPECT_EQ(bus.stats().host_frames, 300);
  EXPECT_GT(bus.counters().enobufs, 0) << "the queue was full: the sender waited on it";
  s.stop(false);
}

TEST(Scheduler, PerPlanPeriod) {
  ManualClock clock;
  Rig r(clock, 50 * kMs);  // default 50 ms, the plan asks for 2 ms
  Plan p = make_plan(1, 20, 0);
  p.t_msg_ns = 2 * kMs;
  const int64_t t0 = clock.mono_ns();
  r.sched.submit_plan(p);
  clock.run_until(t0 + 100 * kMs);
  const auto s = r.snapshot();
  ASSERT_EQ(s.size(), 20u);
  for (size_t k = 0; k < s.size(); ++k) EXPECT_EQ(s[k].t, t0 + static_cast<int64_t>(k) * 2 * kMs);
}

TEST(Scheduler, SharedStartAndSkippedSlotsKeepTheTimeline) {
  // Two buses, one plan: each scheduler sends only some slots, both anchored to one start.
  // Frame k goes at start + slot_k * T_msg on either bus (the split array's timeline).
  ManualClock clock;
  const int64_t T = 20 * kMs;
  Rig a(clock, T), b(clock, T);
  Plan pa = make_plan(7, 4, 0), pb = make_plan(7, 3, 10);
  pa.slots = {0, 1, 4, 5};  // bus a skips slots 2, 3 (modules on bus b)
  pb.slots = {2, 3, 6};
  const int64_t start = clock.mono_ns() + 50 * kMs;
  pa.start_ns = pb.start_ns = start;
  a.sched.submit_plan(pa);
  b.sched.submit_plan(pb);
  clock.run_until(start + 10 * T);
  auto check = [&](const std::vector<Sent>& s, const std::vector<int32_t>& slots) {
    ASSERT_EQ(s.size(), slots.size());
    for (size_t i = 0; i < slots.size(); ++i) EXPECT_EQ(s[i].t, start + slots[i] * T) << i;
  };
  check(a.snapshot(), pa.slots);
  check(b.snapshot(), pb.slots);
  EXPECT_EQ(a.sched.counters().late_starts, 0);
  EXPECT_EQ(b.sched.counters().late_starts, 0);
  EXPECT_EQ(a.sched.counters().deadline_misses, 0);
}

TEST(Scheduler, LateSharedStartGoesAtOnceThenCatchesUpAtHalfPeriods) {
  // The plan reached this daemon 40 ms after its shared start: it goes at once (counted), then
  // T_msg / 2 apart until it is back on the timeline the other buses keep, then T_msg apart.
  ManualClock clock;
  const int64_t T = 4 * kMs;
  Rig r(clock, T);
  Plan p = make_plan(3, 40, 0);
  const int64_t t0 = clock.mono_ns();
  p.start_ns = t0 - 40 * kMs;  // 10 slots behind
  r.sched.submit_plan(p);
  clock.run_until(t0 + 200 * kMs);
  const auto s = r.snapshot();
  ASSERT_EQ(s.size(), 40u);
  // Half a period gained per frame: back on the timeline at frame 20 (t0 + 20 T/2 = start + 20 T).
  for (size_t k = 0; k <= 20; ++k) EXPECT_EQ(s[k].t, t0 + static_cast<int64_t>(k) * T / 2) << k;
  for (size_t k = 20; k < 40; ++k) EXPECT_EQ(s[k].t, p.start_ns + static_cast<int64_t>(k) * T);
  EXPECT_EQ(r.sched.counters().late_starts, 1);
  EXPECT_EQ(r.sched.counters().catch_up_frames, 20);
  EXPECT_EQ(r.sched.counters().deadline_misses, 0);
}

TEST(Scheduler, NewPlanEndsTheWaitForAFutureStart) {
  ManualClock clock;
  Rig r(clock, 2 * kMs);
  Plan far = make_plan(1, 1, 0);
  far.start_ns = clock.mono_ns() + 5000 * kMs;  // 5 s ahead
  r.sched.submit_plan(far);
  clock.advance(300 * kMs);  // waits in 100 ms pieces (the watchdog sees the loop alive)
  EXPECT_EQ(r.snapshot().size(), 0u);
  const int64_t t1 = clock.mono_ns();
  r.sched.submit_plan(make_plan(2, 1, 5));  // latest wins, at once
  clock.settle();
  ASSERT_EQ(r.snapshot().size(), 1u);
  EXPECT_EQ(r.snapshot()[0].plan, 2);
  EXPECT_EQ(r.snapshot()[0].t, t1);
}

TEST(Scheduler, StreamUnderrunIsCountedAndResumesWithoutABurst) {
  // An open (streamed) plan runs dry; its next part comes after the frame could have gone:
  // one underrun, and that frame goes at the next period from now (no burst).
  ManualClock clock;
  const int64_t T = 2 * kMs;
  Rig r(clock, T);
  Plan p = make_plan(5, 3, 0);
  p.open = true;
  const int64_t t0 = clock.mono_ns();
  r.sched.submit_plan(p);
  clock.run_until(t0 + 3 * T + kMs);  // frames 0..2; frame 3's slot (t0 + 3T) passed dry
  std::vector<pa_frame> more;
  for (int i = 3; i < 6; ++i) more.push_back(frame(PA_K_T_DCT1D, 0, {i, 1}));
  ASSERT_TRUE(r.sched.append(5, more, {}, 3, false));
  const int64_t t_part = clock.mono_ns();
  clock.run_until(t0 + 20 * T);
  const auto s = r.snapshot();
  ASSERT_EQ(s.size(), 6u);
  EXPECT_EQ(r.sched.counters().stream_underruns, 1);
  EXPECT_EQ(s[3].t, t_part) << "the overdue frame goes when it comes (a period since the last)";
  EXPECT_EQ(s[4].t, s[3].t + T);
  EXPECT_EQ(s[5].t, s[4].t + T);
  EXPECT_EQ(r.sched.counters().plans_completed, 1);
  // A part that comes in time is no underrun.
  Plan q = make_plan(6, 2, 0);
  q.open = true;
  r.sched.submit_plan(q);
  clock.advance(T / 2);  // frame 0 sent; frame 1 due at +T
  ASSERT_TRUE(r.sched.append(6, {frame(PA_K_T_DCT1D, 0, {9, 1})}, {}, 2, false));
  clock.advance(10 * T);
  EXPECT_EQ(r.snapshot().size(), 9u);
  EXPECT_EQ(r.sched.counters().stream_underruns, 1);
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
  ManualClock clock;
  Rig r(clock, 2 * kMs, false);
  std::mutex mu;
  std::vector<std::thread::id> senders;
  std::thread::id handler;
  int calls = 0;
  r.sched.set_sent_hook([&](const pa_frame&, int64_t, int64_t) {
    std::lock_guard<std::mutex> lk(mu);
    senders.push_back(std::this_thread::get_id());
  });
  r.sched.add_event_source(p.r, [&] {
    char c = 0;
    if (read(p.r, &c, 1) != 1) return false;
    {
      std::lock_guard<std::mutex> lk(mu);
      handler = std::this_thread::get_id();
      ++calls;
    }
    r.sched.submit_plan(make_plan(7, 3, c));
    return true;
  });
  r.sched.start();
  clock.settle();
  const int64_t t0 = clock.mono_ns();
  ASSERT_EQ(write(p.w, "\x05", 1), 1);
  clock.run_until(t0 + 10 * kMs);
  r.sched.stop(false);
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
  ManualClock clock;
  const int64_t T = 10 * kMs;
  Rig r(clock, T, false);
  r.sched.add_event_source(p.r, [&] {
    char c = 0;
    if (read(p.r, &c, 1) != 1) return false;
    r.sched.submit_plan(make_plan(2, 3, 100));
    return true;
  });
  r.sched.start();
  clock.settle();
  const int64_t t0 = clock.mono_ns();
  r.sched.submit_plan(make_plan(1, 50, 0));
  clock.run_until(t0 + 2 * T + 3 * kMs);  // frames 0..2, then between two deadlines
  ASSERT_EQ(write(p.w, "x", 1), 1);
  clock.run_until(t0 + 20 * T);
  const auto s = r.snapshot();
  ASSERT_EQ(s.size(), 6u) << "3 of plan 1, plan 2 whole, nothing of plan 1 after it";
  for (size_t k = 0; k < s.size(); ++k) {
    EXPECT_EQ(s[k].plan, k < 3 ? 1 : 2);
    EXPECT_EQ(s[k].t, t0 + static_cast<int64_t>(k) * T) << "frame " << k;
  }
}

TEST(Scheduler, BrokenEventSourceIsDropped) {
  // A source that keeps reporting readable but fails must not spin the (realtime) thread.
  Pipe p;
  ASSERT_GE(p.r, 0);
  close(p.w);  // the read end is at EOF: readable forever
  p.w = -1;
  ManualClock clock;
  Rig r(clock, 2 * kMs, false);
  std::atomic<int> calls{0};
  r.sched.add_event_source(p.r, [&] {
    ++calls;
    return false;
  });
  r.sched.start();
  clock.advance(30 * kMs);
  r.sched.submit_plan(make_plan(1, 2, 0));  // other threads still reach it
  clock.advance(30 * kMs);
  EXPECT_EQ(r.sched.counters().plan_frames_sent, 2);
  r.sched.stop(false);
  EXPECT_EQ(calls.load(), 1);
}
