// Daemon wiring: LCM subscriptions -> validation -> scheduler; bus receive -> feedback; status.
#include "daemon.hpp"

#include <poll.h>         // pollfd, POLLIN
#include <sys/eventfd.h>  // eventfd
#include <unistd.h>       // read, write, close

#include <algorithm>     // std::min, std::max, std::remove_if
#include <cerrno>        // errno
#include <cmath>         // std::lround, std::llround
#include <cstdio>        // std::fprintf
#include <exception>     // std::exception
#include <system_error>  // std::system_error
#include <utility>       // std::move

#include "pinarray/array_state_t.hpp"   // pinarray::array_state_t
#include "pinarray/feedback_t.hpp"      // pinarray::feedback_t
#include "pinarray/module_stats_t.hpp"  // pinarray::module_stats_t
#include "pinarray/plan_t.hpp"          // pinarray::plan_t::DISPLAY_LATCHED
#include "pinarray/status_t.hpp"        // pinarray::status_t
#include "pinarray/stream_ack_t.hpp"    // pinarray::stream_ack_t
#include "plan_validate.hpp"  // plan_from_bytes, command_from_bytes, geometry_frames, kMaxPlanItems
#include "socketcan_bus.hpp"  // SocketCanBus

namespace pinarrayd {

namespace {
constexpr int64_t kMaxStartAheadNs = 60000000000LL;   // plan_t.start_utime at most 60 s ahead
constexpr int64_t kStatsKeepaliveNs = 10000000000LL;  // unchanged STATS: published every 10 s
constexpr size_t kPrepJobs = 16;  // plans on their way through the worker at most

// "part of plan 5 at item 12", for reject reasons.
std::string part_name(const char* kind, const PlanResult& r) {
  return std::string(kind) + " of plan " + std::to_string(r.plan.id) + " at item " +
         std::to_string(r.first_item);
}
}  // namespace

Daemon::Daemon(Config cfg, Clock& clock) : cfg_(std::move(cfg)), clock_(clock) {
  ack_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (ack_fd_ < 0) throw std::system_error(errno, std::generic_category(), "daemon eventfd");
  held_.reserve(kMaxHeldParts);
}

Daemon::~Daemon() {
  shutdown();
  close(ack_fd_);
}

std::string Daemon::start() {
  const uint16_t level = static_cast<uint16_t>(std::lround(cfg_.level * 65536.0));
  if (cfg_.sim()) {
    SimConfig sc;
    sc.rows = cfg_.layout.rows;
    sc.cols = cfg_.layout.cols;
    for (const ModulePlace& m : cfg_.layout.modules)
      sc.modules.push_back(SimModuleSpec{m.node, m.x, m.y});
    sc.bitrate = cfg_.bitrate;
    sc.txqueuelen = cfg_.sim_txqueuelen;
    sc.tau_s = cfg_.sim_tau_s;
    sc.heartbeat = cfg_.sim_heartbeat;
    sc.realtime = cfg_.realtime;
    sc.rt_priority = std::min(99, cfg_.rt_priority + 1);
    auto sb = std::make_unique<SimBus>(sc);
    sim_ = sb.get();
    bus_ = std::move(sb);
  } else {
    auto cb = std::make_unique<SocketCanBus>(cfg_.interface, cfg_.bitrate, cfg_.sndbuf);
    const std::string err = cb->open();
    if (!err.empty()) return err;
    bus_ = std::move(cb);
  }
  // The prediction's shadow modules start where the modules start (pa_core_init defaults).
  for (const ModulePlace& m : cfg_.layout.modules) {
    pa_core c;
    pa_core_init(&c, 0, m.node);
    shadow_.push_back(c);
  }
  predicted_ = shadow_;
  pred_base_ = shadow_;
  // The prediction is only ever read for array_state_t (the simulated bus, array_hz > 0); when
  // nothing publishes it, the sending thread does not apply every frame to every module's shadow
  // (and keeps no commands for it).
  predict_ = cfg_.sim() && cfg_.array_hz > 0;
  pred_frames_.reserve(kMaxPlanItems + 2);  // + the CLEAR and LATCH of a latched plan
  pred_cmds_.reserve(64);

  lcm_ = std::make_unique<lcm::LCM>(cfg_.lcm_url);
  if (!lcm_->good())
    return "LCM did not start (url '" + cfg_.lcm_url + "'; a multicast route is needed)";
  lcm_->subscribe(cfg_.plan_channel_name(), &Daemon::on_plan, this);
  lcm_->subscribe(cfg_.command_channel_name(), &Daemon::on_command, this);

  SchedulerConfig sc;
  sc.t_msg_ns = static_cast<int64_t>(std::llround(cfg_.t_msg_s * 1e9));
  sc.mode = cfg_.mode == "bus-limited" ? SchedMode::BusLimited : SchedMode::Periodic;
  sc.realtime = cfg_.realtime;
  sc.rt_priority = cfg_.rt_priority;
  sc.cpu_latency_qos = cpu_latency_qos_;
  try {
    sched_ = std::make_unique<Scheduler>(*bus_, sc, clock_);
    status_waiter_ = clock_.make_waiter();
  } catch (const std::exception& e) {
    return e.what();
  }
  sched_->set_sent_hook([this](const pa_frame& f, int64_t id, int64_t t) { on_sent(f, id, t); });
  // LCM is handled on the sending thread while it waits: a command or small plan that arrives
  // while the sender is idle goes to the bus from the same thread that decoded it, with no
  // second wake-up. Big plans are validated on the plan worker and come back through its ready
  // descriptor to the same thread, in the order they came (plan_inline_bytes: ~30 items cost
  // ~9 us here; 4,096 cost ~1.2 ms, more than a 1 ms T_msg). LCM's own receive thread was started
  // by subscribe() above, from this (non-realtime) thread, so it does not inherit SCHED_FIFO.
  if (lcm_on_sender_) {
    const int fd = lcm_->getFileno();
    if (fd < 0) return "LCM gave no file descriptor to wait on";
    try {
      // 16 jobs, each with room for the longest valid plan_t (~136 kB): 2.2 MB, locked with
      // the rest, so copying a message in never allocates on the sending thread.
      prep_ = std::make_unique<PlanPrep>(
          cfg_.layout, [this](const std::string& why) { reject(why); }, kPrepJobs,
          max_plan_wire_bytes());
    } catch (const std::exception& e) {
      return e.what();
    }
    sched_->add_event_source(fd, [this] { return lcm_->handle() == 0; });
    sched_->add_event_source(prep_->ready_fd(), [this] {
      take_prepared();
      return true;
    });
    prep_->start(cfg_.realtime ? std::max(1, cfg_.rt_priority - 1) : 0);
  }
  if (cfg_.send_geometry) {
    for (const pa_frame& f : geometry_frames(cfg_.layout, level)) sched_->submit_command(f);
  }
  sched_->start();
  rx_running_ = true;
  rx_thread_ = std::thread([this] { rx_loop(); });
  started_ = true;
  notifier_.ready("bus " + bus_->name() + " open, " + std::to_string(cfg_.layout.modules.size()) +
                  " modules");
  return "";
}

void Daemon::shutdown() {
  if (!started_) return;
  started_ = false;
  notifier_.stopping();
  sched_->stop(cfg_.hold_on_exit);
  if (prep_) prep_->stop();
  rx_running_ = false;
  rx_thread_.join();
}

DaemonCounters Daemon::counters() const {
  std::lock_guard<std::mutex> lk(mu_);
  return counters_;
}

void Daemon::reject(const std::string& reason) {
  const int64_t now = clock_.mono_ns();
  bool log = false;
  int suppressed = 0;
  {
    std::lock_guard<std::mutex> lk(mu_);
    ++counters_.plans_rejected;
    counters_.last_reject_reason = reason;
    // At most ten lines a second: a flood of bad messages must not flood the journal.
    if (now - last_reject_log_ns_ > 100000000LL) {
      log = true;
      suppressed = suppressed_rejects_;
      suppressed_rejects_ = 0;
      last_reject_log_ns_ = now;
    } else {
      ++suppressed_rejects_;
    }
  }
  if (log) {
    std::fprintf(stderr, "pinarrayd: rejected: %s", reason.c_str());
    if (suppressed) std::fprintf(stderr, " (+%d more not logged)", suppressed);
    std::fprintf(stderr, "\n");
  }
}

void Daemon::handle_plan_bytes(const void* buf, size_t n) {
  PlanTrace t;
  t.handler_ns = clock_.mono_ns();
  handle_plan(buf, n, &t, false);
}

void Daemon::handle_plan(const void* buf, size_t n, PlanTrace* trace, bool may_offload) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    ++counters_.plans_received;
  }
  // A big plan goes to the worker, and so does any plan while earlier ones are there (the order
  // they came is the order they are taken). Longer than any valid plan: rejected here at once.
  if (may_offload && prep_ && n <= max_plan_wire_bytes() &&
      (prep_->in_flight() > 0 || n > static_cast<size_t>(cfg_.plan_inline_bytes))) {
    if (prep_->push(buf, n, cmd_epoch_, trace->handler_ns, trace->kernel_rx_real_ns)) {
      std::lock_guard<std::mutex> lk(mu_);
      ++counters_.plans_offloaded;
    } else {
      reject("plan: " + std::to_string(kPrepJobs) +
             " plans still being validated; this one dropped (sent faster than they can be "
             "checked)");
    }
    return;
  }
  PlanResult r = plan_from_bytes(buf, n, cfg_.layout);
  if (!r.ok) {
    reject(r.reason);
    return;
  }
  trace->validated_ns = clock_.mono_ns();
  accept_plan(r, trace, nullptr);
}

void Daemon::take_prepared() {
  while (PrepJob* j = prep_->pop_ready()) {
    if (j->tag != cmd_epoch_) {
      // A cancel or an e-stop came after this plan: it would have been dropped had it been
      // validated at once.
      std::lock_guard<std::mutex> lk(mu_);
      ++counters_.plans_superseded;
    } else {
      PlanTrace t;
      t.handler_ns = j->handler_ns;
      t.kernel_rx_real_ns = j->kernel_rx_real_ns;
      t.validated_ns = j->validated_ns;
      accept_plan(j->result, &t, &j->retired);
    }
    prep_->recycle(j);
  }
}

void Daemon::accept_plan(PlanResult& r, PlanTrace* trace, Plan* replaced) {
  if (r.first_item > 0) {
    handle_part(r);
    return;
  }
  if (r.start_utime > 0 && r.plan.id == shared_plan_id_ && r.start_utime == shared_plan_start_) {
    std::lock_guard<std::mutex> lk(mu_);
    ++counters_.plans_duplicate;  // this daemon has it already: keep its timeline going
    return;
  }
  if (r.start_utime > 0) {
    // The shared start on this host's monotonic clock (wall clocks agree across daemons when
    // NTP/PTP runs; the monotonic clock does not jump while the plan waits).
    const int64_t ahead_ns = r.start_utime * 1000 - clock_.real_ns();
    if (ahead_ns > kMaxStartAheadNs) {
      reject("start_utime " + std::to_string(ahead_ns / 1000000) +
             " ms ahead of this host's clock (more than 60 s: clocks not synchronised?)");
      return;
    }
    r.plan.start_ns = std::max<int64_t>(1, clock_.mono_ns() + ahead_ns);
  }
  shared_plan_id_ = r.start_utime > 0 ? r.plan.id : 0;
  shared_plan_start_ = r.start_utime;
  trace->plan_id = r.plan.id;
  // A new plan (first_item 0) replaces any stream, open or not (latest wins); with more = true
  // it opens one that the next parts continue.
  std::lock_guard<std::mutex> sl(stream_mu_);
  if (r.more && ((stream_.open && stream_.plan_id == r.plan.id) || is_closed(r.plan.id))) {
    // A stream's first part again (the planner missed its receipt): the stream goes on.
    queue_ack(r.plan.id, stream_.plan_id == r.plan.id ? stream_.items : 0, !held_.empty(),
              !(stream_.open && stream_.plan_id == r.plan.id));
    std::lock_guard<std::mutex> lk(mu_);
    ++counters_.stream_repeats;
    return;
  }
  if (stream_.open && stream_.plan_id != r.plan.id) remember_closed(stream_.plan_id);
  stream_ = Stream{};
  held_.clear();
  if (r.more) {
    stream_.open = true;
    stream_.plan_id = r.plan.id;
    stream_.items = r.items;
    stream_.slots = r.slots;
    stream_.display = r.display;
    stream_.rows = r.rows;
    stream_.cols = r.cols;
    stream_.addressing = r.addressing;
    stream_.t_msg_s = r.t_msg_s;
    stream_.last_part_ns = clock_.mono_ns();
    queue_ack(r.plan.id, r.items, false, false);
  }
  r.plan.open = r.more;
  {
    // The final shape is what the modules have been sent so far plus this whole plan; it is
    // worked out later, off this path (update_prediction).
    std::lock_guard<std::mutex> lk(mu_);
    pred_base_ = shadow_;
    pred_frames_.assign(r.plan.frames.begin(), r.plan.frames.end());
    pred_cmds_.clear();
    pred_stream_open_ = r.more;
    pred_pending_ = true;
    ++pred_gen_;
    trace->submitted_ns = clock_.mono_ns();
    trace_ = *trace;  // before the submit: its first frame may go out at once
  }
  sched_->submit_plan(std::move(r.plan), replaced);
}

void Daemon::handle_part(PlanResult& r) {
  std::lock_guard<std::mutex> sl(stream_mu_);
  // The reject reasons name the part; built only when one is rejected (this runs on the sending
  // thread for every part up to plan_inline_bytes).
  const auto what = [&r] { return part_name("part", r); };
  if (!stream_.open || r.plan.id != stream_.plan_id) {
    if (is_closed(r.plan.id) || (r.plan.id == stream_.plan_id && !stream_.open)) {
      // A repeat for a stream that is over (finished, replaced, timed out, cancelled): the
      // planner missed the receipt that said so.
      queue_ack(r.plan.id, r.plan.id == stream_.plan_id ? stream_.items : 0, false, true);
      std::lock_guard<std::mutex> lk(mu_);
      ++counters_.stream_repeats;
      return;
    }
    // Never seen its first part (lost?): ask for it. When it comes it replaces the current plan,
    // as it would have had it not been lost.
    queue_ack(r.plan.id, 0, true, false);
    reject(what() + (stream_.open ? ": the open stream is plan " + std::to_string(stream_.plan_id)
                                  : std::string(": no streamed plan is open (its first part was "
                                                "never received?)")));
    return;
  }
  if (r.display != stream_.display || r.rows != stream_.rows || r.cols != stream_.cols ||
      r.addressing != stream_.addressing || r.t_msg_s != stream_.t_msg_s) {
    reject(what() + ": display, rows, cols, addressing or t_msg_s differ from its first part");
    return;
  }
  if (r.first_item < stream_.items) {  // sent again (its receipt was lost, or a resend crossed)
    queue_ack(stream_.plan_id, stream_.items, !held_.empty(), false);
    std::lock_guard<std::mutex> lk(mu_);
    ++counters_.stream_repeats;
    return;
  }
  if (r.first_item > stream_.items) {
    // Ahead of a missing part: held (at most kMaxHeldParts) until the missing one comes.
    bool have = false;
    for (const PlanResult& h : held_) have = have || h.first_item == r.first_item;
    if (!have && held_.size() < kMaxHeldParts) {
      held_.push_back(std::move(r));
      std::lock_guard<std::mutex> lk(mu_);
      ++counters_.stream_parts_held;
    }
    stream_.last_part_ns = clock_.mono_ns();  // the planner is there: not a timeout
    queue_ack(stream_.plan_id, stream_.items, true, false);
    return;
  }
  if (!append_part(r, "part")) return;
  // Then the held parts that now continue it, in order.
  for (bool more = true; more && stream_.open;) {
    more = false;
    for (size_t i = 0; i < held_.size(); ++i) {
      if (held_[i].first_item != stream_.items) continue;
      PlanResult h = std::move(held_[i]);
      held_.erase(held_.begin() + static_cast<std::ptrdiff_t>(i));
      if (!append_part(h, "held part")) return;
      more = true;
      break;
    }
  }
  // Held parts the stream has passed (a resend with another split) are of no use now.
  held_.erase(std::remove_if(held_.begin(), held_.end(),
                             [&](const PlanResult& h) { return h.first_item < stream_.items; }),
              held_.end());
  if (!stream_.open) {
    held_.clear();
    remember_closed(stream_.plan_id);
  }
  queue_ack(stream_.plan_id, stream_.items, !held_.empty(), !stream_.open);
}

bool Daemon::append_part(PlanResult& r, const char* kind) {
  if (!sched_->append(r.plan.id, r.plan.frames, r.plan.slots, stream_.slots, r.more)) {
    stream_.open = false;
    remember_closed(stream_.plan_id);
    queue_ack(stream_.plan_id, stream_.items, false, true);
    reject(part_name(kind, r) + ": the plan is no longer being sent (cancelled or e-stopped)");
    return false;
  }
  stream_.items += r.items;
  stream_.slots += r.slots;
  stream_.last_part_ns = clock_.mono_ns();
  stream_.open = r.more;
  std::lock_guard<std::mutex> lk(mu_);
  ++counters_.stream_parts;
  // The prediction covers the whole stream so far (from the shape when part 0 came).
  pred_frames_.insert(pred_frames_.end(), r.plan.frames.begin(), r.plan.frames.end());
  pred_stream_open_ = r.more;
  pred_pending_ = true;
  ++pred_gen_;
  return true;
}

void Daemon::remember_closed(int64_t plan_id) {
  const int64_t now = clock_.mono_ns();
  for (ClosedStream& c : closed_) {
    if (c.plan_id == plan_id) {
      c.t_ns = now;
      return;
    }
  }
  closed_[closed_next_] = ClosedStream{plan_id, now};
  closed_next_ = (closed_next_ + 1) % kClosedStreams;
}

bool Daemon::is_closed(int64_t plan_id) const {
  // Only for a while: a later plan that reuses the id (a client's request id) is a new plan.
  const int64_t window = std::max<int64_t>(1000000000LL, std::llround(2e9 * cfg_.stream_timeout_s));
  const int64_t now = clock_.mono_ns();
  for (const ClosedStream& c : closed_)
    if (c.plan_id != 0 && c.plan_id == plan_id && now - c.t_ns < window) return true;
  return false;
}

void Daemon::queue_ack(int64_t plan_id, int32_t items, bool gap, bool closed) {
  StreamAck a{plan_id, items, static_cast<int32_t>(held_.size()), gap, closed};
  if (!acks_.push(a)) {
    std::lock_guard<std::mutex> lk(mu_);
    ++counters_.stream_acks_dropped;  // the status thread is that far behind; the planner's
    return;                           // own resend timer covers it
  }
  const uint64_t one = 1;
  (void)!write(ack_fd_, &one, sizeof(one));
}

void Daemon::publish_acks() {
  uint64_t v = 0;
  (void)!read(ack_fd_, &v, sizeof(v));
  StreamAck a;
  while (acks_.pop(a)) {
    pinarray::stream_ack_t m;
    m.utime = clock_.real_ns() / 1000;
    m.daemon = cfg_.prefix;
    m.plan_id = a.plan_id;
    m.items = a.items;
    m.held = a.held;
    m.gap = a.gap;
    m.closed = a.closed;
    lcm_->publish(cfg_.plan_channel_name() + "_ACK", &m);
    std::lock_guard<std::mutex> lk(mu_);
    ++counters_.stream_acks;
  }
}

void Daemon::check_stream_timeout() {
  std::lock_guard<std::mutex> sl(stream_mu_);
  if (!stream_.open) return;
  const int64_t timeout_ns = static_cast<int64_t>(std::llround(cfg_.stream_timeout_s * 1e9));
  if (clock_.mono_ns() - stream_.last_part_ns < timeout_ns) return;
  stream_.open = false;
  // Closed as if its last part had come: a latched plan gets its LATCH now.
  std::vector<pa_frame> tail;
  if (stream_.display == pinarray::plan_t::DISPLAY_LATCHED) {
    pa_msg m{};
    m.kind = PA_K_CTL_LATCH;
    pa_frame f{};
    (void)pa_encode(&m, &f, nullptr);  // no fields: cannot clamp
    tail.push_back(f);
  }
  const std::vector<int32_t> slots(tail.size(), 0);
  const bool appended = sched_->append(stream_.plan_id, tail, slots, stream_.slots, false);
  std::fprintf(stderr, "pinarrayd: plan %lld: no part for %.3f s after item %d; stream closed%s\n",
               static_cast<long long>(stream_.plan_id), cfg_.stream_timeout_s, stream_.items,
               appended && !tail.empty() ? " (LATCH sent)" : "");
  remember_closed(stream_.plan_id);
  held_.clear();
  queue_ack(stream_.plan_id, stream_.items, false, true);
  std::lock_guard<std::mutex> lk(mu_);
  ++counters_.streams_timed_out;
  if (appended) pred_frames_.insert(pred_frames_.end(), tail.begin(), tail.end());
  pred_stream_open_ = false;
  pred_pending_ = true;
  ++pred_gen_;
}

void Daemon::handle_command_bytes(const void* buf, size_t n) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    ++counters_.commands_received;
  }
  CommandResult r = command_from_bytes(buf, n, cfg_.layout);
  if (!r.ok) {
    reject(r.reason);
    return;
  }
  if (r.action != CommandAction::Frame) {
    ++cmd_epoch_;  // plans still on the worker came before this: they are dropped when back
    std::lock_guard<std::mutex> sl(stream_mu_);
    if (stream_.open) {  // nothing to append to after a cancel or an e-stop
      stream_.open = false;
      held_.clear();
      remember_closed(stream_.plan_id);
      queue_ack(stream_.plan_id, stream_.items, false, true);
    }
  }
  switch (r.action) {
    case CommandAction::Estop:
      sched_->estop(r.frame);
      break;
    case CommandAction::Cancel:
      sched_->cancel_plan();
      break;
    case CommandAction::Frame:
      sched_->submit_command(r.frame);
      break;
  }
}

void Daemon::on_plan(const lcm::ReceiveBuffer* rb, const std::string&) {
  PlanTrace t;
  t.handler_ns = clock_.mono_ns();
  t.kernel_rx_real_ns = rb->recv_utime * 1000;
  handle_plan(rb->data, rb->data_size, &t, true);
}

void Daemon::on_command(const lcm::ReceiveBuffer* rb, const std::string&) {
  handle_command_bytes(rb->data, rb->data_size);
}

void Daemon::on_sent(const pa_frame& f, int64_t plan_id, int64_t t_ns) {
  PlanTrace done;
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (predict_) {
      for (pa_core& c : shadow_) pa_core_handle(&c, &f);
      if (plan_id == 0) {  // commands are not in the plan's prediction yet
        // While a stream is open its prediction is worked out again for each part: it needs
        // every command since the plan came, not only those since the last prediction.
        if (pred_pending_ || pred_stream_open_) pred_cmds_.push_back(f);
        if (!pred_pending_) {
          for (pa_core& c : predicted_) pa_core_handle(&c, &f);
        }
      }
    }
    if (plan_id != 0 && plan_id != counters_.last_plan_id) {  // the first frame of a new plan
      counters_.last_plan_id = plan_id;
      counters_.last_plan_first_frame_utime = clock_.real_ns() / 1000;
      if (trace_.plan_id == plan_id && trace_.sent_ns == 0) {
        trace_.sent_ns = t_ns;
        done = trace_;
      }
    }
  }
  if (extra_hook_) extra_hook_(f, plan_id, t_ns);
  if (trace_hook_ && done.sent_ns != 0) trace_hook_(done);
}

void Daemon::rx_loop() {
  int64_t last_reopen_try = 0;
  while (rx_running_) {
    if (!cfg_.sim() && bus_->state() == BusState::Down) {
      // Idle bus: nobody sends, so the receive side notices the interface coming back.
      const int64_t now = mono_ns();
      if (now - last_reopen_try > 100000000LL) {
        last_reopen_try = now;
        bus_->reopen();  // the scheduler sees the reopen count and re-sends the shape
      }
    }
    RxFrame rx{};
    if (!bus_->receive(&rx, 100)) continue;
    if (rx.error) continue;  // state and counters already updated by the bus
    pa_msg m{};
    if (pa_decode(&rx.frame, &m) != PA_OK) continue;
    if (m.kind == PA_K_FEEDBACK) {
      pinarray::feedback_t fb;
      fb.utime = rx.t_ns / 1000;
      fb.node = m.node;
      fb.position = m.f[PA_FEEDBACK_POSITION] / 65536.0;
      fb.target = m.f[PA_FEEDBACK_TARGET] / 65536.0;
      fb.flags = static_cast<int16_t>(m.f[PA_FEEDBACK_FLAGS]);
      fb.rx_overflows = static_cast<int16_t>(m.f[PA_FEEDBACK_RX_OVERFLOWS]);
      fb.rejects = static_cast<int16_t>(m.f[PA_FEEDBACK_REJECTS]);
      lcm_->publish(cfg_.prefix + "FEEDBACK", &fb);
      std::lock_guard<std::mutex> lk(mu_);
      ++counters_.feedback_published;
    } else if (m.kind == PA_K_STATS) {
      // Every module sends STATS once a second: published when a counter changed, else every
      // 10 s, so tens of daemons of one array do not flood their shared LCM group.
      StatsSeen& seen = stats_seen_[m.node & 0x7F];
      const int32_t now_vals[5] = {m.f[PA_STATS_TEC], m.f[PA_STATS_REC], m.f[PA_STATS_EFLG],
                                   m.f[PA_STATS_RX_OVERFLOWS], m.f[PA_STATS_REJECTS]};
      bool changed = !seen.any;
      for (int k = 0; k < 5; ++k) changed = changed || now_vals[k] != seen.v[k];
      if (!changed && rx.t_ns - seen.t_ns < kStatsKeepaliveNs) continue;
      seen.any = true;
      seen.t_ns = rx.t_ns;
      for (int k = 0; k < 5; ++k) seen.v[k] = now_vals[k];
      pinarray::module_stats_t st;
      st.utime = rx.t_ns / 1000;
      st.node = m.node;
      st.tec = static_cast<int16_t>(m.f[PA_STATS_TEC]);
      st.rec = static_cast<int16_t>(m.f[PA_STATS_REC]);
      st.eflg = static_cast<int16_t>(m.f[PA_STATS_EFLG]);
      st.rx_overflows = m.f[PA_STATS_RX_OVERFLOWS];
      st.rejects = m.f[PA_STATS_REJECTS];
      lcm_->publish(cfg_.prefix + "STATS", &st);
      std::lock_guard<std::mutex> lk(mu_);
      ++counters_.stats_published;
    } else if (m.kind == PA_K_HEARTBEAT) {
      if (m.f[PA_HEARTBEAT_VERSION] != PA_PROTOCOL_VERSION ||
          static_cast<uint32_t>(m.f[PA_HEARTBEAT_LAYOUT_HASH]) != PA_LAYOUT_HASH) {
        std::lock_guard<std::mutex> lk(mu_);
        if (counters_.heartbeat_mismatches++ == 0) {
          std::fprintf(
              stderr, "pinarrayd: node %d runs protocol %d hash 0x%08x, daemon %d 0x%08x\n", m.node,
              m.f[PA_HEARTBEAT_VERSION], static_cast<uint32_t>(m.f[PA_HEARTBEAT_LAYOUT_HASH]),
              PA_PROTOCOL_VERSION, PA_LAYOUT_HASH);
        }
      }
    } else if (m.kind == PA_K_IDENT && cfg_.verbose) {
      std::fprintf(stderr, "pinarrayd: node %d uid 0x%08x at (%d, %d) of %dx%d\n", m.node,
                   static_cast<uint32_t>(m.f[PA_IDENT_UID]), m.f[PA_IDENT_COL], m.f[PA_IDENT_ROW],
                   m.f[PA_IDENT_ROWS_M1] + 1, m.f[PA_IDENT_COLS_M1] + 1);
    }
  }
}

void Daemon::publish_status() {
  const SchedulerCounters sc = sched_->counters();
  const PeriodStats ps = sched_->period_stats();
  const BusCounters bc = bus_->counters();
  pinarray::status_t s;
  s.utime = clock_.real_ns() / 1000;
  s.version = pinarray::status_t::VERSION;
  s.bus = bus_->name();
  s.frames_sent = sc.frames_sent;
  {
    std::lock_guard<std::mutex> lk(mu_);
    s.plans_received = counters_.plans_received;
    s.plans_rejected = counters_.plans_rejected;
    s.last_plan_id = counters_.last_plan_id;
    s.last_plan_first_frame_utime = counters_.last_plan_first_frame_utime;
    s.late_starts = sc.late_starts;
    s.catch_up_frames = sc.catch_up_frames;
    s.stream_underruns = sc.stream_underruns;
    s.streams_timed_out = counters_.streams_timed_out;
    s.last_reject_reason = counters_.last_reject_reason;
  }
  s.frames_dropped = bc.rx_dropped;
  s.queue_depth = sc.queue_depth;
  s.current_plan_id = sc.current_plan_id;
  s.deadline_misses = sc.deadline_misses;
  s.period_p50_us = ps.p50_us;
  s.period_p99_us = ps.p99_us;
  s.period_max_us = ps.max_us;
  s.bus_state = static_cast<int8_t>(bus_->state());
  s.tx_errors = static_cast<int32_t>(bc.tx_errors);
  s.rx_errors = static_cast<int32_t>(bc.rx_errors);
  s.enobufs = bc.enobufs;
  lcm_->publish(cfg_.prefix + "STATUS", &s);
}

void Daemon::update_prediction() {
  std::vector<pa_core> p;
  std::vector<pa_frame> frames;
  uint64_t gen = 0;
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (!pred_pending_) return;
    p = pred_base_;
    frames = pred_frames_;
    gen = pred_gen_;
  }
  // The heavy part (every frame on every module) without the lock: the sending thread's
  // hand-off hook takes it after each frame.
  for (const pa_frame& f : frames) {
    for (pa_core& c : p) pa_core_handle(&c, &f);
  }
  std::lock_guard<std::mutex> lk(mu_);
  if (gen != pred_gen_) return;  // a newer plan came meanwhile: its prediction next time
  for (const pa_frame& f : pred_cmds_) {
    for (pa_core& c : p) pa_core_handle(&c, &f);
  }
  predicted_.swap(p);
  if (!pred_stream_open_) pred_cmds_.clear();
  pred_pending_ = false;
}

void Daemon::publish_array() {
  if (!sim_) return;
  update_prediction();
  const std::vector<SimModuleView> v = sim_->snapshot();
  pinarray::array_state_t a;
  a.utime = clock_.real_ns() / 1000;
  a.rows = static_cast<int16_t>(cfg_.layout.rows);
  a.cols = static_cast<int16_t>(cfg_.layout.cols);
  a.n = a.rows * a.cols;
  const float nan = std::nanf("");
  a.target.assign(static_cast<size_t>(a.n), nan);  // places without a module stay NaN
  a.predicted.assign(static_cast<size_t>(a.n), nan);
  a.position.assign(static_cast<size_t>(a.n), nan);
  for (const SimModuleView& m : v) {
    const size_t i = static_cast<size_t>(m.y) * static_cast<size_t>(a.cols) + m.x;
    a.target[i] = static_cast<float>(m.target);
    a.position[i] = static_cast<float>(m.position);
  }
  {
    std::lock_guard<std::mutex> lk(mu_);
    for (size_t k = 0; k < predicted_.size() && k < cfg_.layout.modules.size(); ++k) {
      const ModulePlace& mp = cfg_.layout.modules[k];
      const size_t i = static_cast<size_t>(mp.y) * static_cast<size_t>(a.cols) + mp.x;
      a.predicted[i] = static_cast<float>(pa_core_target(&predicted_[k]) / 65536.0);
    }
  }
  lcm_->publish(cfg_.prefix + "ARRAY", &a);
}

std::string Daemon::status_line() const {
  const SchedulerCounters sc = sched_->counters();
  const PeriodStats ps = sched_->period_stats();
  const BusCounters bc = bus_->counters();
  const DaemonCounters dc = counters();
  char buf[400];
  std::snprintf(buf, sizeof(buf),
                "bus %s state %d sent %lld plans %lld rejected %lld queue %d misses %lld "
                "period p50 %.1f p99 %.1f max %.1f us enobufs %lld rx %lld drop %lld%s%s%s",
                bus_->name().c_str(), static_cast<int>(bus_->state()),
                static_cast<long long>(sc.frames_sent), static_cast<long long>(dc.plans_received),
                static_cast<long long>(dc.plans_rejected), sc.queue_depth,
                static_cast<long long>(sc.deadline_misses), ps.p50_us, ps.p99_us, ps.max_us,
                static_cast<long long>(bc.enobufs), static_cast<long long>(bc.rx_frames),
                static_cast<long long>(bc.rx_dropped), sc.realtime ? " rt" : "",
                sc.memlocked ? " mlocked" : "", sc.cpu_latency ? " cpu-latency-0" : "");
  return buf;
}

void Daemon::run(const std::atomic<bool>& stop, const std::atomic<int>* stall_request) {
  const int64_t status_ns = static_cast<int64_t>(1e9 / cfg_.status_hz);
  const int64_t array_ns = cfg_.array_hz > 0 ? static_cast<int64_t>(1e9 / cfg_.array_hz) : 0;
  int64_t next_status = clock_.mono_ns(), next_array = next_status,
          next_line = next_status + 1000000000LL;
  while (!stop.load()) {
    // Sleep until the next thing to publish or check (few wakeups: matters on small boards and
    // in the emulated test VM), at most 20 ms so the watchdog check stays prompt. LCM messages
    // are handled on the sending thread, unless set_lcm_on_sender(false) moved them here.
    {
      int64_t next = std::min(next_status, next_line);
      if (array_ns) next = std::min(next, next_array);
      const int64_t now = clock_.mono_ns();
      const int64_t until =
          std::max<int64_t>(now + 1000000, std::min<int64_t>(next, now + 20000000));
      if (lcm_on_sender_) {
        pollfd p{ack_fd_, POLLIN, 0};  // a stream receipt to publish
        status_waiter_->wait(until, &p, 1);
      } else {
        lcm_->handleTimeout(static_cast<int>((until - now) / 1000000));
      }
    }
    publish_acks();
    if (stall_request && cfg_.test_hooks) sched_->set_stall(stall_request->load() != 0);
    const int64_t now = clock_.mono_ns();
    notifier_.watchdog(sched_->progress(), now);
    check_stream_timeout();
    if (now >= next_status) {
      publish_status();
      next_status += status_ns;
      if (next_status < now) next_status = now + status_ns;
    }
    if (array_ns && now >= next_array) {
      publish_array();
      next_array += array_ns;
      if (next_array < now) next_array = now + array_ns;
    }
    if (now >= next_line) {
      next_line = now + 1000000000LL;
      const std::string line = status_line();
      if (cfg_.verbose) std::fprintf(stderr, "pinarrayd: %s\n", line.c_str());
      notifier_.status(line);
    }
  }
  shutdown();
  publish_acks();
  publish_status();        // the final counters
  status_waiter_.reset();  // this thread waits no more (a manual clock stops counting it)
}

}  // namespace pinarrayd
