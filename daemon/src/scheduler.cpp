// The sending thread: absolute deadlines, latest-wins plans, commands first, e-stop bypass.
#include "scheduler.hpp"

#include <pthread.h>       // pthread_setschedparam
#include <sched.h>         // SCHED_FIFO, sched_param
#include <sys/mman.h>      // mlockall
#include <sys/resource.h>  // getrlimit, RLIMIT_MEMLOCK
#include <unistd.h>        // geteuid

#include <algorithm>  // std::nth_element, std::max
#include <chrono>     // std::chrono::milliseconds
#include <cstdio>     // std::fprintf

namespace pinarrayd {

namespace {
// Waits longer than this (a future start, an empty slot) sleep on the condition variable so a
// new plan or stop() ends them; shorter ones sleep to the absolute deadline for precision.
constexpr int64_t kLongWait = 2000000;    // ns
constexpr int64_t kIdleWake = 100000000;  // ns: the loop runs at least this often (watchdog)

std::chrono::steady_clock::time_point steady(int64_t mono_ns) {
  // steady_clock is CLOCK_MONOTONIC on Linux (libstdc++), the clock of mono_ns().
  return std::chrono::steady_clock::time_point(std::chrono::nanoseconds(mono_ns));
}
}  // namespace

Scheduler::Scheduler(Bus& bus, SchedulerConfig cfg) : bus_(bus), cfg_(cfg) {
  periods_.reserve(cfg_.period_window);
}

Scheduler::~Scheduler() {
  stop(false);
}

void Scheduler::start() {
  std::lock_guard<std::mutex> lk(mu_);
  if (running_) return;
  running_ = true;
  stopping_ = false;
  thread_ = std::thread([this] { run(); });
}

void Scheduler::stop(bool hold) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (!running_) return;
    stopping_ = true;
  }
  cv_.notify_all();
  thread_.join();  // the sending thread returns after the frame in flight
  {
    std::lock_guard<std::mutex> lk(mu_);
    running_ = false;
  }
  if (hold) {
    pa_msg m{};
    m.kind = PA_K_CTL_HOLD;
    pa_frame f{};
    if (pa_encode(&m, &f, nullptr) == PA_OK) {
      std::lock_guard<std::mutex> sl(send_mu_);
      if (send_blocking(bus_, f, mono_ns() + 200000000LL) == SendResult::Ok) {
        std::lock_guard<std::mutex> lk(mu_);
        ++counters_.frames_sent;
        ++counters_.command_frames_sent;
      }
    }
  }
  bus_.flush(500);
}

void Scheduler::submit_plan(Plan p) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (plan_pos_ < plan_.frames.size()) ++counters_.plans_replaced;
    plan_ = std::move(p);
    plan_pos_ = 0;
    anchor_ = true;
    ++plan_gen_;
    counters_.current_plan_id = plan_.id;
    ++counters_.plans_started;
  }
  cv_.notify_all();
}

void Scheduler::submit_command(const pa_frame& f) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    commands_.push_back(f);
  }
  cv_.notify_all();
}

void Scheduler::cancel_plan() {
  std::lock_guard<std::mutex> lk(mu_);
  plan_.frames.clear();
  plan_pos_ = 0;
}

void Scheduler::restart_shape() {
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (plan_.frames.empty()) return;
    plan_pos_ = 0;
    anchor_ = true;
    ++plan_gen_;
    plan_.start_ns = 0;  // the shared start has passed: re-send at once
    ++counters_.restarts;
  }
  cv_.notify_all();
}

void Scheduler::estop(const pa_frame& f) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    commands_.clear();
    plan_.frames.clear();  // nothing to re-send after an e-stop either
    plan_pos_ = 0;
    estop_gen_.fetch_add(1);
  }
  std::lock_guard<std::mutex> sl(send_mu_);
  if (send_blocking(bus_, f, mono_ns() + 100000000LL) == SendResult::Ok) {
    if (hook_) hook_(f, 0, mono_ns());
    std::lock_guard<std::mutex> lk(mu_);
    ++counters_.frames_sent;
    ++counters_.command_frames_sent;
  }
}

SchedulerCounters Scheduler::counters() const {
  std::lock_guard<std::mutex> lk(mu_);
  SchedulerCounters c = counters_;
  c.queue_depth = static_cast<int32_t>(commands_.size() + (plan_.frames.size() - plan_pos_));
  return c;
}

PeriodStats Scheduler::period_stats() const {
  std::vector<int64_t> v;
  {
    std::lock_guard<std::mutex> lk(mu_);
    v = periods_;
  }
  PeriodStats s;
  s.samples = v.size();
  if (v.empty()) return s;
  auto pct = [&](double q) {
    const size_t k = static_cast<size_t>(q * static_cast<double>(v.size() - 1));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return static_cast<double>(v[k]) / 1000.0;
  };
  s.p50_us = pct(0.50);
  s.p99_us = pct(0.99);
  s.max_us = static_cast<double>(*std::max_element(v.begin(), v.end())) / 1000.0;
  return s;
}

std::vector<int64_t> Scheduler::period_samples_ns() const {
  std::lock_guard<std::mutex> lk(mu_);
  return all_periods_;
}

void Scheduler::setup_realtime() {
  if (!cfg_.realtime) return;
  sched_param sp{};
  sp.sched_priority = cfg_.rt_priority;
  // Only this thread: LCM, status and receive threads stay SCHED_OTHER.
  const bool rt = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
  // MCL_FUTURE under a finite RLIMIT_MEMLOCK would make later allocations fail, so lock only
  // when the limit is unbounded or we hold CAP_IPC_LOCK's usual stand-in, root.
  rlimit rl{};
  bool ml = false;
  if (getrlimit(RLIMIT_MEMLOCK, &rl) == 0 && (rl.rlim_cur == RLIM_INFINITY || geteuid() == 0)) {
    ml = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
  }
  std::lock_guard<std::mutex> lk(mu_);
  counters_.realtime = rt;
  counters_.memlocked = ml;
}

bool Scheduler::next_frame(pa_frame* f, int64_t* plan_id, int64_t* t_msg) {
  *t_msg = plan_.t_msg_ns > 0 && plan_pos_ < plan_.frames.size() ? plan_.t_msg_ns : cfg_.t_msg_ns;
  if (!commands_.empty()) {
    *f = commands_.front();
    commands_.pop_front();
    *plan_id = 0;
    return true;
  }
  if (plan_pos_ < plan_.frames.size()) {
    *f = plan_.frames[plan_pos_++];
    *plan_id = plan_.id;
    if (plan_pos_ == plan_.frames.size()) ++counters_.plans_completed;
    return true;
  }
  return false;
}

void Scheduler::send_one(const pa_frame& f, int64_t plan_id) {
  const uint64_t gen = estop_gen_.load();
  for (;;) {
    progress_.fetch_add(1, std::memory_order_relaxed);
    SendResult r;
    {
      std::lock_guard<std::mutex> sl(send_mu_);
      if (estop_gen_.load() != gen) return;  // an e-stop overtook this frame: drop it
      r = bus_.try_send(f);
      if (r == SendResult::Ok) {
        if (hook_) hook_(f, plan_id, mono_ns());
        std::lock_guard<std::mutex> lk(mu_);
        ++counters_.frames_sent;
        ++(plan_id ? counters_.plan_frames_sent : counters_.command_frames_sent);
        return;
      }
    }
    if (r == SendResult::WouldBlock) {
      // Keep the frame and wait for room: nothing lost, nothing reordered. A short wait keeps
      // the loop (and the watchdog) alive on a bus that never drains.
      bus_.wait_writable(mono_ns() + 50000000LL);
      std::lock_guard<std::mutex> lk(mu_);
      if (stopping_) return;
      continue;
    }
    // Down: reopen, then the current shape goes out again from its first frame.
    while (!bus_.reopen()) {
      progress_.fetch_add(1, std::memory_order_relaxed);
      {
        std::lock_guard<std::mutex> lk(mu_);
        if (stopping_) return;
      }
      sleep_until_mono(mono_ns() + 100000000LL);
    }
    // The loop sees the reopen count change and restarts the shape (once, whoever reopened).
    std::lock_guard<std::mutex> lk(mu_);
    if (plan_id == 0) commands_.push_front(f);  // a command is re-sent itself
    return;
  }
}

void Scheduler::run() {
  setup_realtime();
  int64_t next = 0;       // absolute deadline of the next frame while streaming
  int64_t last_send = 0;  // when the previous frame was handed to the bus
  bool streaming = false;
  for (;;) {
    progress_.fetch_add(1, std::memory_order_relaxed);
    while (stall_.load()) {  // test hook: no progress, no frames
      sleep_until_mono(mono_ns() + 10000000LL);
      std::lock_guard<std::mutex> lk(mu_);
      if (stopping_) return;
    }
    int64_t t_msg = cfg_.t_msg_ns;
    const bool periodic = cfg_.mode == SchedMode::Periodic;
    int64_t deadline = 0;  // periodic: when the frame picked next goes
    uint64_t gen = 0;      // the plan generation that deadline was computed for
    const int64_t reopens = bus_.counters().reopens;
    {
      std::unique_lock<std::mutex> lk(mu_);
      if (stopping_) return;
      if (reopens != seen_reopens_) {
        // The bus came back (reopened here or by the receive thread): the modules may have
        // missed frames, so the current shape goes out again from its first frame.
        seen_reopens_ = reopens;
        std::fprintf(stderr,
                     "pinarrayd: bus %s reopened; re-sending the current shape (%zu frames)\n",
                     bus_.name().c_str(), plan_.frames.size());
        if (!plan_.frames.empty()) {
          plan_pos_ = 0;
          anchor_ = true;
          ++plan_gen_;
          plan_.start_ns = 0;
          ++counters_.restarts;
          streaming = false;
        }
      }
      if (commands_.empty() && plan_pos_ >= plan_.frames.size()) {
        streaming = false;
        // Idle: wake on new work, or after 100 ms so the watchdog sees the loop alive.
        cv_.wait_for(lk, std::chrono::milliseconds(100));
        continue;
      }
      t_msg =
          plan_.t_msg_ns > 0 && plan_pos_ < plan_.frames.size() ? plan_.t_msg_ns : cfg_.t_msg_ns;
      if (periodic) {
        const int64_t now = mono_ns();
        // After idle the first frame goes at once if a whole period has passed since the last.
        if (!streaming) next = last_send == 0 ? now : std::max(now, last_send + t_msg);
        deadline = next;
        if (commands_.empty()) {
          // A plan frame: on the plan's timeline, fixed when its first frame is picked (a
          // shared start, or the next free period), never earlier than one T_msg after the
          // previous frame. Behind the timeline (after a miss) frames keep T_msg apart and do
          // not catch up in a burst; a skipped slot brings them back onto it. A plan with a
          // shared start is one timeline for several buses: behind it, frames go T_msg / 2
          // apart until this bus is back with the others.
          const int64_t slot = plan_.slot(plan_pos_);
          if (anchor_) {
            anchor_ = false;
            if (plan_.start_ns > 0) {
              base_ = plan_.start_ns;
              if (base_ + slot * t_msg < next) ++counters_.late_starts;
            } else {
              base_ = next - slot * t_msg;
            }
          }
          const int64_t on_time = base_ + slot * t_msg;
          deadline = std::max(next, on_time);
          if (plan_.start_ns > 0 && streaming && on_time < next) {
            deadline = std::max(on_time, last_send + t_msg / 2);
            ++counters_.catch_up_frames;
          }
        }
      }
      gen = plan_gen_;
    }
    if (periodic) {
      const int64_t now = mono_ns();
      if (deadline - now > kLongWait) {
        // A future start or an empty slot: wait where a new plan, a command or stop() wakes
        // the loop (and the watchdog sees progress), then look again.
        std::unique_lock<std::mutex> lk(mu_);
        cv_.wait_until(lk, steady(std::min(deadline - kLongWait / 2, now + kIdleWake)));
        continue;
      }
      if (deadline > now) sleep_until_mono(deadline);
    }
    pa_frame f{};
    int64_t plan_id = 0;
    {
      // Pick after the sleep: a plan that arrived meanwhile replaces the old one's next frame
      // (its own timeline decides when: look again unless that is now).
      std::lock_guard<std::mutex> lk(mu_);
      if (stopping_) return;
      if (periodic && plan_gen_ != gen && commands_.empty()) continue;
      if (!next_frame(&f, &plan_id, &t_msg)) continue;
    }
    send_one(f, plan_id);
    const int64_t t = mono_ns();
    {
      std::lock_guard<std::mutex> lk(mu_);
      if (streaming && last_send != 0 && (!periodic || deadline == next)) {  // not a gap
        const int64_t dt = t - last_send;
        if (periods_.size() < cfg_.period_window) {
          periods_.push_back(dt);
        } else {
          periods_[period_next_] = dt;
          period_next_ = (period_next_ + 1) % cfg_.period_window;
        }
        if (cfg_.record_all_periods) all_periods_.push_back(dt);
      }
      if (periodic) {
        // Late by more than a period: count every slot lost and re-anchor, never catch up in
        // a burst (the modules would see frames closer than T_msg; a shared-start plan
        // regains its timeline at T_msg / 2, above).
        if (t > deadline + t_msg) {
          counters_.deadline_misses += (t - deadline) / t_msg;
          next = t + t_msg;
        } else {
          next = deadline + t_msg;
        }
      }
    }
    last_send = t;
    streaming = true;
  }
}

}  // namespace pinarrayd
