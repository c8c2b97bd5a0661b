// Simulated CAN bus and modules: a discrete-event model paced to real time.
#include "sim_bus.hpp"

#include <pthread.h>  // pthread_setschedparam
#include <sched.h>    // SCHED_FIFO

#include <algorithm>  // std::min, std::max
#include <chrono>     // std::chrono::nanoseconds
#include <cmath>      // std::exp, std::lround

#include "can_timing.hpp"  // can_frame_ns, can_frame_bits

namespace pinarrayd {

namespace {
constexpr int64_t kSecond = 1000000000LL;
}  // namespace

SimBus::SimBus(SimConfig cfg) : cfg_(std::move(cfg)) {
  const int64_t now = mono_ns();
  real_offset_ = real_ns() - now;
  bus_free_ = now;
  modules_.reserve(cfg_.modules.size());
  for (size_t i = 0; i < cfg_.modules.size(); ++i) {
    Module m{};
    m.spec = cfg_.modules[i];
    pa_core_init(&m.core, 0x5A000000u + static_cast<uint32_t>(m.spec.node), m.spec.node);
    m.tgt_hu = pa_core_target(&m.core);
    m.pos_hu = m.tgt_hu;
    m.t_pos = now;
    m.t_start = now;
    // Spread heartbeats over the second like real modules that were powered at random times.
    m.next_heartbeat = now + kSecond / 4 + static_cast<int64_t>(i) * (kSecond / 64);
    m.next_feedback = 0;
    modules_.push_back(std::move(m));
  }
  thread_ = std::thread([this] { run(); });
}

SimBus::~SimBus() {
  {
    std::lock_guard<std::mutex> lk(mu_);
    running_ = false;
  }
  work_cv_.notify_all();
  space_cv_.notify_all();
  rx_cv_.notify_all();
  thread_.join();
}

SendResult SimBus::try_send(const pa_frame& f) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (host_q_.size() >= static_cast<size_t>(cfg_.txqueuelen)) {
      ++counters_.enobufs;
      return SendResult::WouldBlock;
    }
    host_q_.push_back(Pending{f, mono_ns()});
    ++counters_.tx_frames;
  }
  work_cv_.notify_one();
  return SendResult::Ok;
}

bool SimBus::wait_writable(int64_t deadline_ns) {
  std::unique_lock<std::mutex> lk(mu_);
  const auto tp = std::chrono::steady_clock::time_point(std::chrono::nanoseconds(deadline_ns));
  return space_cv_.wait_until(lk, tp, [&] {
    return !running_ || host_q_.size() < static_cast<size_t>(cfg_.txqueuelen);
  }) && running_;
}

bool SimBus::receive(RxFrame* out, int timeout_ms) {
  std::unique_lock<std::mutex> lk(mu_);
  if (!rx_cv_.wait_for(lk, std::chrono::milliseconds(timeout_ms),
                       [&] { return !running_ || !rx_q_.empty(); }) ||
      rx_q_.empty()) {
    return false;
  }
  *out = rx_q_.front();
  rx_q_.pop_front();
  return true;
}

bool SimBus::flush(int timeout_ms) {
  std::unique_lock<std::mutex> lk(mu_);
  return space_cv_.wait_for(lk, std::chrono::milliseconds(timeout_ms),
                            [&] { return host_q_.empty(); });
}

BusCounters SimBus::counters() const {
  std::lock_guard<std::mutex> lk(mu_);
  return counters_;
}

SimBusStats SimBus::stats() const {
  std::lock_guard<std::mutex> lk(mu_);
  return stats_;
}

void SimBus::advance(Module& m, int64_t t) const {
  // First-order lag toward the target: exact solution over the elapsed time.
  if (t <= m.t_pos) return;
  const double dt = static_cast<double>(t - m.t_pos) * 1e-9;
  const double a = cfg_.tau_s > 0 ? std::exp(-dt / cfg_.tau_s) : 0.0;
  m.pos_hu = m.tgt_hu + (m.pos_hu - m.tgt_hu) * a;
  m.t_pos = t;
}

std::vector<SimModuleView> SimBus::snapshot() const {
  std::lock_guard<std::mutex> lk(mu_);
  const int64_t now = mono_ns();
  std::vector<SimModuleView> v;
  v.reserve(modules_.size());
  for (const Module& cm : modules_) {
    Module m = cm;  // advance a copy: the snapshot must not change the model's state
    advance(m, now);
    v.push_back(SimModuleView{m.spec.node, m.spec.x, m.spec.y, m.tgt_hu / 65536.0,
                              m.pos_hu / 65536.0, m.core.flags, m.core.frames, m.core.rejects});
  }
  return v;
}

void SimBus::queue_feedback(Module& m, int64_t t) {
  advance(m, t);
  pa_msg fb{};
  fb.kind = PA_K_FEEDBACK;
  fb.node = m.core.node;
  fb.f[PA_FEEDBACK_POSITION] =
      static_cast<int32_t>(std::lround(std::min(65535.0, std::max(0.0, m.pos_hu))));
  fb.f[PA_FEEDBACK_TARGET] = m.tgt_hu;
  fb.f[PA_FEEDBACK_FLAGS] = m.core.flags;
  fb.f[PA_FEEDBACK_RX_OVERFLOWS] = m.core.rx_overflows;
  fb.f[PA_FEEDBACK_REJECTS] = m.core.rejects;
  fb.f[PA_FEEDBACK_SEQ] = m.fb_seq++;
  pa_frame f{};
  if (pa_encode(&fb, &f, nullptr) == PA_OK) m.tx.push_back(Pending{f, t});
}

void SimBus::queue_ident(Module& m, int64_t t) {
  pa_msg id{};
  id.kind = PA_K_IDENT;
  id.node = m.core.node;
  id.f[PA_IDENT_UID] = static_cast<int32_t>(m.core.uid);
  id.f[PA_IDENT_COL] = m.core.geom.x;
  id.f[PA_IDENT_ROW] = m.core.geom.y;
  id.f[PA_IDENT_COLS_M1] = m.core.geom.cols - 1;
  id.f[PA_IDENT_ROWS_M1] = m.core.geom.rows - 1;
  pa_frame f{};
  if (pa_encode(&id, &f, nullptr) == PA_OK) m.tx.push_back(Pending{f, t});
}

void SimBus::queue_heartbeat(Module& m, int64_t t) {
  pa_msg hb{};
  hb.kind = PA_K_HEARTBEAT;
  hb.node = m.core.node;
  hb.f[PA_HEARTBEAT_VERSION] = PA_PROTOCOL_VERSION;
  hb.f[PA_HEARTBEAT_LAYOUT_HASH] = static_cast<int32_t>(PA_LAYOUT_HASH);
  hb.f[PA_HEARTBEAT_STATE] = m.core.flags;
  hb.f[PA_HEARTBEAT_UPTIME] = static_cast<int32_t>(((t - m.t_start) / kSecond) & 0xFFFF);
  pa_frame f{};
  if (pa_encode(&hb, &f, nullptr) == PA_OK) m.tx.push_back(Pending{f, t});
  queue_stats(m, t);
}

void SimBus::queue_stats(Module& m, int64_t t) {
  pa_msg st{};  // a simulated controller has no bus errors: TEC, REC, EFLG stay 0
  st.kind = PA_K_STATS;
  st.node = m.core.node;
  st.f[PA_STATS_RX_OVERFLOWS] = m.core.rx_overflows;
  st.f[PA_STATS_REJECTS] = m.core.rejects;
  st.f[PA_STATS_SEQ] = m.stats_seq++;
  pa_frame f{};
  if (pa_encode(&st, &f, nullptr) == PA_OK) m.tx.push_back(Pending{f, t});
}

void SimBus::deliver_host(const pa_frame& f, int64_t t) {
  for (Module& m : modules_) {
    advance(m, t);
    const uint8_t before = m.core.feedback_period;
    const uint8_t act = pa_core_handle(&m.core, &f);
    m.tgt_hu = pa_core_target(&m.core);
    if (act & PA_ACT_FEEDBACK) {
      queue_feedback(m, t);
      if (m.core.feedback_period == 0) {
        m.next_feedback = 0;
      } else if (m.core.feedback_period != before || m.next_feedback == 0) {
        m.next_feedback = t + m.core.feedback_period * 10000000LL;
      }
    }
    if (act & PA_ACT_IDENT) queue_ident(m, t);
  }
}

void SimBus::fire_timers(int64_t t) {
  for (Module& m : modules_) {
    while (cfg_.heartbeat && m.next_heartbeat <= t) {
      queue_heartbeat(m, m.next_heartbeat);
      m.next_heartbeat += kSecond;
    }
    while (m.next_feedback != 0 && m.next_feedback <= t) {
      queue_feedback(m, m.next_feedback);
      m.next_feedback += m.core.feedback_period * 10000000LL;
    }
  }
}

int64_t SimBus::next_timer() const {
  int64_t next = INT64_MAX;
  for (const Module& m : modules_) {
    if (cfg_.heartbeat) next = std::min(next, m.next_heartbeat);
    if (m.next_feedback != 0) next = std::min(next, m.next_feedback);
  }
  return next;
}

void SimBus::run() {
  if (cfg_.realtime) {
    sched_param sp{};
    sp.sched_priority = cfg_.rt_priority;
    (void)pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);  // best effort
  }
  std::unique_lock<std::mutex> lk(mu_);
  while (running_) {
    const int64_t now = mono_ns();
    fire_timers(now);
    // Everyone with a frame pending competes; the earliest ready time decides when the wire
    // next starts a frame, and among those ready by then the lowest identifier wins.
    int64_t earliest = INT64_MAX;
    if (!host_q_.empty()) earliest = host_q_.front().t_ready;
    for (const Module& m : modules_) {
      if (!m.tx.empty()) earliest = std::min(earliest, m.tx.front().t_ready);
    }
    if (earliest == INT64_MAX) {
      const int64_t wake = std::min(next_timer(), now + kSecond / 10);
      work_cv_.wait_until(lk,
                          std::chrono::steady_clock::time_point(std::chrono::nanoseconds(wake)));
      continue;
    }
    const int64_t start = std::max(bus_free_, earliest);
    int winner = -1;  // -1: host, else module index
    uint16_t best = 0xFFFF;
    int contenders = 0;
    if (!host_q_.empty() && host_q_.front().t_ready <= start) {
      best = host_q_.front().f.id;
      ++contenders;
    }
    for (size_t i = 0; i < modules_.size(); ++i) {
      const Module& m = modules_[i];
      if (m.tx.empty() || m.tx.front().t_ready > start) continue;
      ++contenders;
      if (m.tx.front().f.id < best) {
        best = m.tx.front().f.id;
        winner = static_cast<int>(i);
      }
    }
    stats_.arbitration_losses += contenders > 0 ? contenders - 1 : 0;
    const pa_frame f =
        winner < 0 ? host_q_.front().f : modules_[static_cast<size_t>(winner)].tx.front().f;
    const int64_t end = start + can_frame_ns(f, cfg_.bitrate);
    lk.unlock();
    sleep_until_mono(end);
    lk.lock();
    if (!running_) break;
    bus_free_ = end;
    stats_.busy_ns += end - start;
    if (winner < 0) {
      host_q_.pop_front();
      ++stats_.host_frames;
      stats_.host_bits += can_frame_bits(f).total();
      stats_.last_host_end_ns = end;
      deliver_host(f, end);
      space_cv_.notify_all();
    } else {
      modules_[static_cast<size_t>(winner)].tx.pop_front();
      ++stats_.module_frames;
      if (rx_q_.size() >= cfg_.rx_queue) {
        ++counters_.rx_dropped;
      } else {
        rx_q_.push_back(RxFrame{f, end + real_offset_, false});
        ++counters_.rx_frames;
        rx_cv_.notify_one();
      }
    }
  }
}

}  // namespace pinarrayd
