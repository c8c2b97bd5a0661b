// The sending thread: absolute deadlines, latest-wins plans, commands first, e-stop bypass, and
// the message source handled while it waits.
#include "scheduler.hpp"

#include <poll.h>          // poll, pollfd, POLLIN
#include <pthread.h>       // pthread_setschedparam
#include <sched.h>         // SCHED_FIFO, sched_param
#include <sys/eventfd.h>   // eventfd, EFD_NONBLOCK
#include <sys/mman.h>      // mlockall
#include <sys/resource.h>  // getrlimit, RLIMIT_MEMLOCK
#include <unistd.h>        // geteuid, read, write, close

#include <algorithm>     // std::nth_element, std::max
#include <cerrno>        // errno, EINTR
#include <cstdio>        // std::fprintf
#include <stdexcept>     // std::logic_error
#include <system_error>  // std::system_error

namespace pinarrayd {

namespace {
constexpr int64_t kIdleWake = 100000000;  // ns: the loop runs at least this often (watchdog)
}  // namespace

Scheduler::Scheduler(Bus& bus, SchedulerConfig cfg, Clock& clock)
    : bus_(bus), cfg_(cfg), clock_(clock) {
  periods_.reserve(cfg_.period_window);
  wake_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (wake_fd_ < 0) throw std::system_error(errno, std::generic_category(), "scheduler eventfd");
}

Scheduler::~Scheduler() {
  stop(false);
  close(wake_fd_);
}

void Scheduler::add_event_source(int fd, std::function<bool()> on_ready) {
  if (n_sources_ == kMaxSources) throw std::logic_error("scheduler: more than kMaxSources sources");
  sources_[n_sources_++] = Source{fd, std::move(on_ready)};
}

void Scheduler::wake() {
  // The sending thread re-evaluates after whatever it handled; only other threads must wake it.
  if (std::this_thread::get_id() == sender_id_.load(std::memory_order_relaxed)) return;
  const uint64_t one = 1;
  // EAGAIN only when the counter is saturated: a wake is pending anyway.
  (void)!write(wake_fd_, &one, sizeof(one));
}

void Scheduler::handle_sources(const pollfd* p) {
  for (size_t i = 0; i < n_sources_; ++i) {
    if (sources_[i].fd < 0 || !p[i].revents) continue;
    if (!sources_[i].on_ready()) {
      std::fprintf(stderr, "pinarrayd: message source %zu failed; no longer polled\n", i);
      sources_[i].fd = -1;
    }
  }
}

bool Scheduler::wait_until(int64_t deadline_ns) {
  pollfd p[1 + kMaxSources];
  p[0] = {wake_fd_, POLLIN, 0};
  for (size_t i = 0; i < n_sources_; ++i) p[1 + i] = {sources_[i].fd, POLLIN, 0};  // -1: skipped
  // The frame first: a message waiting too is handled at the next wait.
  if (waiter_->wait(deadline_ns, p, 1 + n_sources_)) return true;
  uint64_t v = 0;
  if (p[0].revents & POLLIN) (void)!read(wake_fd_, &v, sizeof(v));
  handle_sources(p + 1);
  return clock_.mono_ns() >= deadline_ns;
}

void Scheduler::poll_events() {
  if (n_sources_ == 0) return;
  pollfd p[kMaxSources];
  for (size_t i = 0; i < n_sources_; ++i) p[i] = {sources_[i].fd, POLLIN, 0};
  if (poll(p, n_sources_, 0) > 0) handle_sources(p);
}

void Scheduler::start() {
  std::lock_guard<std::mutex> lk(mu_);
  if (running_) return;
  running_ = true;
  stopping_ = false;
  waiter_ = clock_.make_waiter();  // before the thread: a manual clock waits for it from now
  thread_ = std::thread([this] { run(); });
}

void Scheduler::stop(bool hold) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (!running_) return;
    stopping_ = true;
  }
  wake();
  thread_.join();  // the sending thread returns after the frame in flight
  waiter_.reset();
  {
    std::lock_guard<std::mutex> lk(mu_);
    running_ = false;
    counters_.cpu_latency = false;
  }
  cpu_latency_.release();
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

void Scheduler::submit_plan(Plan p, Plan* replaced) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (plan_pos_ < plan_.frames.size()) ++counters_.plans_replaced;
    if (replaced) *replaced = std::move(plan_);
    plan_ = std::move(p);
    plan_pos_ = 0;
    anchor_ = true;
    ++plan_gen_;
    counters_.current_plan_id = plan_.id;
    ++counters_.plans_started;
  }
  wake();
}

void Scheduler::submit_command(const pa_frame& f) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    commands_.push_back(f);
  }
  wake();
}

bool Scheduler::append(int64_t plan_id, const std::vector<pa_frame>& frames,
                       const std::vector<int32_t>& slots, int32_t slot_base, bool more) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (!plan_.open || plan_.id != plan_id) return false;
    const bool dry = plan_pos_ >= plan_.frames.size();
    if (dry && plan_pos_ > 0 && !frames.empty()) {
      // Dry since the last frame: an underrun if that frame's period is over (the next frame
      // could have gone). The loop then sends it at the next period from now, never in a burst.
      const int64_t t_msg = plan_.t_msg_ns > 0 ? plan_.t_msg_ns : cfg_.t_msg_ns;
      const int64_t period = cfg_.mode == SchedMode::Periodic ? t_msg : 0;
      if (clock_.mono_ns() > last_plan_send_ns_ + period) ++counters_.stream_underruns;
    }
    if (!plan_.slots.empty() || !slots.empty()) {
      // Keep one slot per frame: a plan without explicit slots has slot i for frame i.
      for (size_t i = plan_.slots.size(); i < plan_.frames.size(); ++i)
        plan_.slots.push_back(static_cast<int32_t>(i));
      for (size_t i = 0; i < frames.size(); ++i)
        plan_.slots.push_back(slot_base + (i < slots.size() ? slots[i] : static_cast<int32_t>(i)));
    }
    plan_.frames.insert(plan_.frames.end(), frames.begin(), frames.end());
    plan_.open = more;
    if (!more && dry && frames.empty() && plan_pos_ > 0) ++counters_.plans_completed;
  }
  wake();
  return true;
}

void Scheduler::cancel_plan() {
  std::lock_guard<std::mutex> lk(mu_);
  plan_.frames.clear();
  plan_.slots.clear();
  plan_.open = false;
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
  wake();
}

void Scheduler::estop(const pa_frame& f) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    commands_.clear();
    plan_.frames.clear();  // nothing to re-send after an e-stop either
    plan_.slots.clear();
    plan_.open = false;
    plan_pos_ = 0;
    estop_gen_.fetch_add(1);
  }
  std::lock_guard<std::mutex> sl(send_mu_);
  if (send_blocking(bus_, f, mono_ns() + 100000000LL) == SendResult::Ok) {  // the bus's time
    if (hook_) hook_(f, 0, clock_.mono_ns());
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
  const bool qos = cfg_.cpu_latency_qos && cpu_latency_.acquire(0);
  std::lock_guard<std::mutex> lk(mu_);
  counters_.realtime = rt;
  counters_.memlocked = ml;
  counters_.cpu_latency = qos;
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
    if (plan_pos_ == plan_.frames.size() && !plan_.open) ++counters_.plans_completed;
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
        const int64_t t = clock_.mono_ns();
        if (hook_) hook_(f, plan_id, t);
        std::lock_guard<std::mutex> lk(mu_);
        if (plan_id != 0) last_plan_send_ns_ = t;
        ++counters_.frames_sent;
        ++(plan_id ? counters_.plan_frames_sent : counters_.command_frames_sent);
        return;
      }
    }
    if (r == SendResult::WouldBlock) {
      // Keep the frame and wait for room: nothing lost, nothing reordered. Messages (an e-stop,
      // a newer plan) are handled between the waits; a short wait keeps them and the watchdog
      // alive on a bus that never drains.
      poll_events();
      if (estop_gen_.load() != gen) return;
      bus_.wait_writable(mono_ns() + 10000000LL);  // the bus keeps real time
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
      wait_until(clock_.mono_ns() + 100000000LL);  // messages are still handled meanwhile
    }
    // The loop sees the reopen count change and restarts the shape (once, whoever reopened).
    std::lock_guard<std::mutex> lk(mu_);
    if (plan_id == 0) commands_.push_front(f);  // a command is re-sent itself
    return;
  }
}

void Scheduler::run() {
  sender_id_.store(std::this_thread::get_id());
  setup_realtime();
  int64_t next = 0;       // absolute deadline of the next frame while streaming
  int64_t last_send = 0;  // when the previous frame was handed to the bus
  bool streaming = false;
  for (;;) {
    progress_.fetch_add(1, std::memory_order_relaxed);
    while (stall_.load()) {  // test hook: no progress, no frames, no messages handled
      pollfd p{wake_fd_, POLLIN, 0};
      uint64_t v = 0;
      if (!waiter_->wait(clock_.mono_ns() + 10000000LL, &p, 1) && (p.revents & POLLIN))
        (void)!read(wake_fd_, &v, sizeof(v));
      std::lock_guard<std::mutex> lk(mu_);
      if (stopping_) return;
    }
    int64_t t_msg = cfg_.t_msg_ns;
    const bool periodic = cfg_.mode == SchedMode::Periodic;
    int64_t deadline = 0;   // periodic: when the frame picked next goes
    bool catch_up = false;  // that deadline is under T_msg after the last frame (shared start)
    uint64_t gen = 0;       // the plan generation that deadline was computed for
    const int64_t reopens = bus_.counters().reopens;
    bool idle = false;
    {
      std::lock_guard<std::mutex> lk(mu_);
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
      idle = commands_.empty() && plan_pos_ >= plan_.frames.size();
      t_msg =
          plan_.t_msg_ns > 0 && plan_pos_ < plan_.frames.size() ? plan_.t_msg_ns : cfg_.t_msg_ns;
      if (periodic && !idle) {
        const int64_t now = clock_.mono_ns();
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
            catch_up = true;
          }
        }
      }
      gen = plan_gen_;
    }
    if (idle) {
      streaming = false;
      // Idle: wake on a message or new work, or after 100 ms so the watchdog sees the loop alive.
      wait_until(clock_.mono_ns() + kIdleWake);
      continue;
    }
    bool waited = false;
    if (periodic) {
      const int64_t now = clock_.mono_ns();
      if (deadline > now) {
        // Messages are handled while waiting; after one, look again (a newer plan replaces the
        // next frame, a cancel leaves nothing to send). A long wait (a future start, an empty
        // slot) is cut into 100 ms pieces so the watchdog sees the loop alive.
        if (!wait_until(std::min(deadline, now + kIdleWake)) || clock_.mono_ns() < deadline)
          continue;
        waited = true;
      }
    }
    // At line rate or late there was no wait: still see e-stops and newer plans. (After idle the
    // thread has just left a wait that handled them.)
    if (!waited && streaming) poll_events();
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
    const int64_t t = clock_.mono_ns();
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
      if (catch_up) ++counters_.catch_up_frames;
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
