// The sending thread: one frame per T_msg on absolute deadlines (or at line rate), plans with
// latest-wins replacement, commands ahead of plans, e-stop at once; it also handles the message
// source (LCM) while it waits, so a new plan reaches the bus without a second thread's wake-up.
#pragma once

#include <atomic>      // std::atomic
#include <cstdint>     // int64_t
#include <deque>       // std::deque
#include <functional>  // std::function
#include <memory>      // std::unique_ptr
#include <mutex>       // std::mutex
#include <thread>      // std::thread
#include <vector>      // std::vector

#include <poll.h>  // pollfd

#include "bus.hpp"          // Bus, pa_frame
#include "clock.hpp"        // Clock, Waiter, system_clock
#include "cpu_latency.hpp"  // CpuLatencyRequest

namespace pinarrayd {

struct Plan {
  int64_t id = 0;
  std::vector<pa_frame> frames;
  int64_t t_msg_ns = 0;  // 0: the scheduler's default
  // Periodic mode: frame i goes at start + slots[i] * T_msg. Empty slots: 0, 1, 2, ... A gap
  // is an item skipped for another bus: every daemon of a split array keeps the same timeline.
  std::vector<int32_t> slots;
  // CLOCK_MONOTONIC ns of slot 0 (plan_t.start_utime on this host's clock); 0: as soon as the
  // period allows. Never earlier than one T_msg after the previous frame.
  int64_t start_ns = 0;
  // A streamed plan whose last part has not come yet (append() adds to it): running dry then
  // is an underrun, not the plan's end.
  bool open = false;

  int64_t slot(size_t i) const { return slots.empty() ? static_cast<int64_t>(i) : slots[i]; }
};

enum class SchedMode { Periodic, BusLimited };

struct SchedulerConfig {
  int64_t t_msg_ns = 5000000;
  SchedMode mode = SchedMode::Periodic;
  bool realtime = true;  // try SCHED_FIFO + mlockall; fall back quietly when not permitted
  // With realtime: also hold the PM QoS CPU latency at 0 us while running (when permitted), so
  // idle CPUs wake at once for the sending thread.
  bool cpu_latency_qos = true;
  int rt_priority = 50;
  size_t period_window = 4096;      // samples kept for the status percentiles
  bool record_all_periods = false;  // benchmarks: keep every sample
};

struct PeriodStats {
  double p50_us = 0, p99_us = 0, max_us = 0;  // intervals between consecutive frames
  size_t samples = 0;
};

struct SchedulerCounters {
  int64_t frames_sent = 0;
  int64_t plan_frames_sent = 0;
  int64_t command_frames_sent = 0;
  int64_t deadline_misses = 0;
  int64_t plans_started = 0;
  int64_t plans_replaced = 0;  // a plan arrived while the previous one still had frames
  int64_t plans_completed = 0;
  int64_t restarts = 0;          // shape re-sent from its start after the bus came back
  int64_t late_starts = 0;       // plans whose start_ns had passed when their first frame could go
  int64_t catch_up_frames = 0;   // frames sent T_msg / 2 apart to regain a shared timeline
  int64_t stream_underruns = 0;  // an open plan ran dry and its next part came after the frame
                                 // could have gone (that frame then goes one T_msg later)
  int64_t current_plan_id = 0;
  int32_t queue_depth = 0;  // frames left in the current plan + pending commands
  bool realtime = false;    // SCHED_FIFO was granted
  bool memlocked = false;
  bool cpu_latency = false;  // the PM QoS CPU latency request (0 us) is held
};

// Called from the sending thread right after a frame was handed to the bus.
// plan_id is the plan the frame belongs to (0: a command), t_ns the scheduler clock's mono_ns().
using SentHook = std::function<void(const pa_frame&, int64_t plan_id, int64_t t_ns)>;

class Scheduler {
 public:
  // Slots, waits and the sent hook's times are on clock (a manual clock in tests); the bus keeps
  // real time for its own waits (wait_writable, flush).
  Scheduler(Bus& bus, SchedulerConfig cfg, Clock& clock = system_clock());
  ~Scheduler();
  Scheduler(const Scheduler&) = delete;
  Scheduler& operator=(const Scheduler&) = delete;

  void set_sent_hook(SentHook h) { hook_ = std::move(h); }  // before start()
  // Before start(): while the sending thread waits (idle, until the next deadline, for room on
  // the bus) it also polls fd, and when fd is readable it calls on_ready itself. on_ready returns
  // false when the source is broken; the thread then stops polling it. At most kMaxSources. The
  // daemon adds LCM's file descriptor with lcm.handle() (a small plan is decoded, validated and
  // submitted on the thread that sends it, with no hand-off to wake) and its plan worker's
  // ready descriptor (big plans, validated on the worker, taken over here).
  static constexpr size_t kMaxSources = 2;
  void add_event_source(int fd, std::function<bool()> on_ready);
  void start();
  // Finish the frame in flight, then stop; with hold, broadcast CTL_HOLD last.
  void stop(bool hold);

  // Latest wins: p replaces whatever is left of the current plan. With replaced, the old plan is
  // moved there instead of freed here (the sending thread hands it to another thread to free).
  void submit_plan(Plan p, Plan* replaced = nullptr);
  // A command frame: goes out ahead of the plan's next frame.
  void submit_command(const pa_frame& f);
  // Streaming: add frames to the current plan if it is plan_id and still open; slots continue
  // the plan's timeline (part-relative slots are offset by slot_base). more = false closes it.
  // False (and nothing changes) when the current plan is another one or closed.
  bool append(int64_t plan_id, const std::vector<pa_frame>& frames,
              const std::vector<int32_t>& slots, int32_t slot_base, bool more);
  // Drop the rest of the current plan (command_t CANCEL).
  void cancel_plan();
  // After the bus was reopened elsewhere: send the current shape again from its first frame.
  void restart_shape();
  // E-stop: drop plan and pending commands, hand the frame to the bus now from this thread.
  void estop(const pa_frame& f);

  SchedulerCounters counters() const;
  PeriodStats period_stats() const;
  std::vector<int64_t> period_samples_ns() const;  // record_all_periods only
  // Increments on every pass of the sending loop: the watchdog's proof of progress.
  uint64_t progress() const { return progress_.load(std::memory_order_relaxed); }
  // Test hook: a stalled sending thread stops making progress (and sends nothing).
  void set_stall(bool s) { stall_.store(s); }

 private:
  void run();
  // Wait until the absolute time deadline_ns on the clock or an event: a wake() from another
  // thread, or the event source (handled before returning). True when the deadline passed.
  bool wait_until(int64_t deadline_ns);
  // Handle the event source if it is readable now, without waiting.
  void poll_events();
  // Another thread changed the queue: the sending thread re-evaluates.
  void wake();
  bool next_frame(pa_frame* f, int64_t* plan_id, int64_t* t_msg);
  void send_one(const pa_frame& f, int64_t plan_id);
  void setup_realtime();

  Bus& bus_;
  SchedulerConfig cfg_;
  Clock& clock_;
  std::unique_ptr<Waiter> waiter_;  // the sending thread's, from start() until it has ended
  SentHook hook_;
  mutable std::mutex mu_;
  int wake_fd_ = -1;  // eventfd: submissions from other threads, stop
  struct Source {
    int fd = -1;  // -1: none, or dropped after it failed
    std::function<bool()> on_ready;
  };
  Source sources_[kMaxSources];
  size_t n_sources_ = 0;
  // Call on_ready of each source whose pollfd (p[i], same order) is readable.
  void handle_sources(const pollfd* p);
  std::atomic<std::thread::id> sender_id_{};
  std::mutex send_mu_;  // one frame in flight: the sending thread and estop() take turns
  std::deque<pa_frame> commands_;
  Plan plan_;
  size_t plan_pos_ = 0;
  int64_t last_plan_send_ns_ = 0;  // when the current plan's latest frame went (underruns)
  bool anchor_ = true;     // the current plan's timeline is fixed when its first frame is picked
  int64_t base_ = 0;       // CLOCK_MONOTONIC ns of the current plan's slot 0
  uint64_t plan_gen_ = 0;  // counts plan changes (new plan, restart) under mu_
  int64_t seen_reopens_ = 0;
  bool running_ = false;
  bool stopping_ = false;
  std::atomic<uint64_t> progress_{0};
  std::atomic<bool> stall_{false};
  std::atomic<uint64_t> estop_gen_{0};  // a frame picked before an e-stop is dropped
  SchedulerCounters counters_;
  CpuLatencyRequest cpu_latency_;
  std::vector<int64_t> periods_;  // ring of frame-to-frame intervals while streaming, ns
  size_t period_next_ = 0;
  std::vector<int64_t> all_periods_;
  std::thread thread_;
};

}  // namespace pinarrayd
