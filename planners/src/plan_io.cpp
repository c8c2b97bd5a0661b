// Plans to plan_t (whole or streamed in parts), shape requests from shape_request_t, and the
// planner service.
#include "pinarray/planners/plan_io.hpp"

#include <poll.h>  // ppoll, pollfd, POLLIN

#include <algorithm>  // std::max, std::min
#include <chrono>     // std::chrono::system_clock, steady_clock
#include <cstdio>     // std::fprintf
#include <stdexcept>  // std::invalid_argument, std::logic_error
#include <utility>    // std::move

#include "pinarray/planners/quantize.hpp"  // check_frame
#include "pinarray/protocol.h"             // PA_LAYOUT_HASH

namespace pinarray::planners {

static int64_t now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// Everything of a plan_t but its items (a whole plan's, or a stream's parts').
static pinarray::plan_t header(int64_t plan_id, int8_t display, const std::string& source, int rows,
                               int cols, bool wave) {
  pinarray::plan_t m;
  m.utime = now_us();
  m.version = pinarray::plan_t::VERSION;
  m.layout_hash = static_cast<int32_t>(PA_LAYOUT_HASH);
  m.first_item = 0;  // a whole plan, not a streamed part
  m.more = false;
  m.plan_id = plan_id;
  m.source = source;
  m.display = wave ? pinarray::plan_t::DISPLAY_RAW : display;
  m.clear_first = !wave && display == pinarray::plan_t::DISPLAY_PROGRESSIVE;
  m.rows = static_cast<int16_t>(rows);
  m.cols = static_cast<int16_t>(cols);
  m.t_msg_s = 0.0;
  m.start_utime = 0;
  // Setpoints name the module (1 + y * cols + x): right for any node map and for an array
  // split over several daemons, each of which sends only its own modules' items.
  m.addressing = pinarray::plan_t::ADDRESS_MODULE;
  m.num_items = 0;
  return m;
}

static pinarray::plan_item_t to_item(const pa_msg& it) {
  check_frame(it);  // never publish a frame the daemon would have to clamp
  pinarray::plan_item_t i;
  i.kind = it.kind;
  i.node = it.node;
  i.replace = it.replace != 0;
  for (int k = 0; k < 7; ++k) i.field[k] = k < PA_MAX_FIELDS ? it.f[k] : 0;
  return i;
}

pinarray::plan_t to_lcm(const Plan& p, int64_t plan_id, int8_t display, const std::string& source) {
  if (!p.unsendable.empty()) throw std::invalid_argument(p.unsendable);
  pinarray::plan_t m = header(plan_id, display, source, p.rows, p.cols, p.method == Method::Wave);
  m.num_items = static_cast<int32_t>(p.items.size());
  for (const pa_msg& it : p.items) m.items.push_back(to_item(it));
  return m;
}

PlanStreamer::PlanStreamer(lcm::LCM& lcm, std::string channel, int64_t plan_id, int8_t display,
                           std::string source, int rows, int cols, lcm::LCM* acks)
    : lcm_(lcm),
      channel_(std::move(channel)),
      pending_(header(plan_id, display, source, rows, cols, false)),
      acks_(acks) {
  pending_.items.reserve(64);
  if (acks_) {
    ack_sub_ = acks_->subscribe(channel_ + "_ACK", &PlanStreamer::on_ack, this);
    run_acks_ = true;
    ack_thread_ = std::thread([this] { ack_loop(); });
  }
}

PlanStreamer::~PlanStreamer() {
  if (parts_ > 0 && !finished_) {
    pending_.items.clear();  // frames of a failed plan: not sent
    publish(false);
  }
  if (acks_) {
    run_acks_ = false;
    ack_thread_.join();
    acks_->unsubscribe(ack_sub_);
  }
}

void PlanStreamer::frame(const pa_msg& m) {
  if (finished_) throw std::logic_error("PlanStreamer: frame after finish");
  pending_.items.push_back(to_item(m));
  if (parts_ == 0 || steady::now() - last_ >= kStreamPartInterval) publish(true);
}

void PlanStreamer::finish() {
  if (finished_) return;
  publish(false);
  if (!acks_) {
    confirmed_ = true;
    return;
  }
  // Until every daemon that answered has the whole stream (the receipts thread resends). No
  // answer at all: the first part may be what was lost; nobody listening costs kFinishWait.
  const auto until = steady::now() + kFinishWait;
  for (;;) {
    {
      std::lock_guard<std::mutex> lk(mu_);
      if (all_closed_locked()) break;
    }
    if (steady::now() >= until) break;
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  std::lock_guard<std::mutex> lk(mu_);
  confirmed_ = all_closed_locked();
}

int PlanStreamer::resends() const {
  std::lock_guard<std::mutex> lk(mu_);
  return resends_;
}

void PlanStreamer::send(const pinarray::plan_t& part) {
  if (lcm_.publish(channel_, &part) != 0)  // lcm_publish is thread-safe
    std::fprintf(stderr, "pinarray-plan: LCM publish of plan %lld part at item %d failed\n",
                 static_cast<long long>(part.plan_id), part.first_item);
}

void PlanStreamer::publish(bool more) {
  pending_.utime = now_us();
  pending_.first_item = first_;
  pending_.more = more;
  pending_.num_items = static_cast<int32_t>(pending_.items.size());
  last_utime_ = pending_.utime;  // before the publish: the daemon may send before it returns
  if (acks_) {
    // Kept before it goes: its receipt may come back before publish returns.
    std::lock_guard<std::mutex> lk(mu_);
    sent_.push_back(Sent{pending_, steady::now(), kResendAfter});
  }
  send(pending_);
  last_ = steady::now();
  if (parts_ == 0) first_utime_ = last_utime_;
  ++parts_;
  first_ += pending_.num_items;
  pending_.items.clear();
  if (!more) finished_ = true;
}

void PlanStreamer::ack_loop() {
  const int fd = acks_->getFileno();
  while (run_acks_.load()) {
    // Receipts (on_ack), or a quarter of kResendAfter passed (LCM's own timeout counts in ms).
    pollfd p{fd, POLLIN, 0};
    const timespec quarter{0, std::chrono::nanoseconds(kResendAfter).count() / 4};
    if (ppoll(&p, 1, &quarter, nullptr) > 0) acks_->handle();
    std::lock_guard<std::mutex> lk(mu_);
    check_timers_locked(steady::now());
  }
}

void PlanStreamer::on_ack(const lcm::ReceiveBuffer*, const std::string&,
                          const pinarray::stream_ack_t* a) {
  if (a->plan_id != pending_.plan_id) return;  // fixed at construction: no race
  std::lock_guard<std::mutex> lk(mu_);
  Receipt& r = daemons_[a->daemon];
  r.items = std::max(r.items, a->items);
  r.closed = r.closed || a->closed;
  if (a->gap && !a->closed) resend_locked(a->items, steady::now());  // missing: at once
}

void PlanStreamer::resend_locked(int32_t item, steady::time_point now) {
  for (Sent& s : sent_) {
    // The part that starts at item (at the end of the stream: the last, empty part).
    if (s.part.first_item != item || (s.part.num_items == 0 && s.part.more)) continue;
    // Several receipts name the same gap (each later part that arrives reports it again): one
    // resend per back-off.
    if (now - s.at < s.wait) return;
    send(s.part);
    s.at = now;
    // Three tries kResendAfter apart (a resend lost too costs one more kResendAfter, not a
    // doubling), then backing off: a daemon that stopped answering is not flooded.
    if (++s.tries >= 3) s.wait = std::min<std::chrono::microseconds>(s.wait * 2, kMaxWait);
    ++resends_;
    return;
  }
}

bool PlanStreamer::all_closed_locked() const {
  if (daemons_.empty()) return false;
  for (const auto& d : daemons_)
    if (!d.second.closed) return false;
  return true;
}

void PlanStreamer::check_timers_locked(steady::time_point now) {
  if (sent_.empty() || all_closed_locked()) return;
  // What some daemon that answered still lacks; nobody answered: the first part.
  int32_t need = sent_.back().part.first_item + sent_.back().part.num_items;
  bool missing = daemons_.empty();
  if (missing) need = 0;
  for (const auto& d : daemons_) {
    if (d.second.closed) continue;
    need = std::min(need, d.second.items);
    missing = true;
  }
  if (missing) resend_locked(need, now);
}

Plan plan_and_stream(const Shape& shape, Method method, Options o, PlanStreamer& st) {
  if (!streams_frames(method))
    throw std::invalid_argument(std::string(method_name(method)) +
                                " plans are not streamed (its frames are final only at the end)");
  o.on_frame = [&st](const pa_msg& m) { st.frame(m); };
  Plan p = plan(shape, method, o);  // throws: st's destructor closes the stream
  if (st.frames() != static_cast<int>(p.items.size()))
    throw std::logic_error("streamed " + std::to_string(st.frames()) + " frames of a plan with " +
                           std::to_string(p.items.size()));
  st.finish();
  return p;
}

Request from_lcm(const pinarray::shape_request_t& r) {
  if (r.version != pinarray::shape_request_t::VERSION)
    throw std::invalid_argument("shape request version " + std::to_string(r.version) +
                                ", expected " + std::to_string(pinarray::shape_request_t::VERSION));
  if (r.rows < 1 || r.cols < 1 || r.rows > 256 || r.cols > 256)
    throw std::invalid_argument("shape request size " + std::to_string(r.rows) + " x " +
                                std::to_string(r.cols) + " (1..256 each)");
  if (r.num_heights != static_cast<int32_t>(r.rows) * r.cols)
    throw std::invalid_argument("shape request has " + std::to_string(r.num_heights) +
                                " heights for " + std::to_string(r.rows) + " x " +
                                std::to_string(r.cols));
  Normalization n;
  switch (r.normalization) {
    case pinarray::shape_request_t::NORM_PAPER:
      n = Normalization::Paper;
      break;
    case pinarray::shape_request_t::NORM_ABOVE:
      n = Normalization::Above;
      break;
    case pinarray::shape_request_t::NORM_NONE:
      n = Normalization::None;
      break;
    default:
      throw std::invalid_argument("unknown normalization " + std::to_string(r.normalization));
  }
  if (r.max_terms < 0) throw std::invalid_argument("max_terms < 0");
  if (!(r.target_error >= 0.0)) throw std::invalid_argument("target_error must be >= 0");
  if (r.display < 0 || r.display > 2) throw std::invalid_argument("unknown display mode");
  Request q;
  q.method = parse_method(r.method);
  Eigen::VectorXd z = Eigen::Map<const Eigen::VectorXd>(r.heights.data(), r.num_heights);
  q.shape = normalize(z, r.rows, r.cols, n, "request");
  q.options.max_terms = r.max_terms;
  q.options.target_error = r.target_error;
  q.display = r.display;
  q.id = r.request_id;
  return q;
}

PlanService::PlanService(lcm::LCM& lcm, std::string plan_channel, const std::string& shape_channel,
                         lcm::LCM* acks)
    : lcm_(lcm), acks_(acks), plan_channel_(std::move(plan_channel)) {
  sub_ = lcm_.subscribe(shape_channel, &PlanService::on_request, this);
}

PlanService::~PlanService() {
  if (sub_) lcm_.unsubscribe(sub_);
}

bool PlanService::handle(const pinarray::shape_request_t& r) {
  pinarray::plan_t out;
  try {
    const Request q = from_lcm(r);
    const std::string source = std::string("pinarray-plan ") + method_name(q.method);
    if (streaming_ && streams_frames(q.method)) {
      // Streamed: parts go out from the planner's thread as it plans; a plan that fails
      // midway is closed with an empty last part (its frames sent so far stay valid).
      PlanStreamer st(lcm_, plan_channel_, q.id, q.display, source, q.shape.rows, q.shape.cols,
                      acks_);
      plan_and_stream(q.shape, q.method, q.options, st);
      last_parts_ = st.parts();
      last_resends_ = st.resends();
      last_first_utime_ = st.first_publish_utime();
      ++handled_;
      return true;
    }
    const Plan p = plan(q.shape, q.method, q.options);
    out = to_lcm(p, q.id, q.display, source);
  } catch (const std::exception& e) {
    ++rejected_;
    last_error_ = e.what();
    std::fprintf(stderr, "pinarray-plan: request %lld rejected: %s\n",
                 static_cast<long long>(r.request_id), e.what());
    return false;
  }
  last_first_utime_ = now_us();  // before the publish, as a stream's
  lcm_.publish(plan_channel_, &out);
  last_parts_ = 1;
  last_resends_ = 0;
  ++handled_;
  return true;
}

}  // namespace pinarray::planners
