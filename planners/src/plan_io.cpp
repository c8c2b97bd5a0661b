// Plans to plan_t, shape requests from shape_request_t, and the planner service.
#include "pinarray/planners/plan_io.hpp"

#include <chrono>     // std::chrono::system_clock
#include <cstdio>     // std::fprintf
#include <stdexcept>  // std::invalid_argument

#include "pinarray/planners/quantize.hpp"  // check_frame

namespace pinarray::planners {

static int64_t now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

pinarray::plan_t to_lcm(const Plan& p, int64_t plan_id, int8_t display, const std::string& source) {
  if (!p.unsendable.empty()) throw std::invalid_argument(p.unsendable);
  pinarray::plan_t m;
  m.utime = now_us();
  m.version = pinarray::plan_t::VERSION;
  m.first_item = 0;  // a whole plan, not a streamed part
  m.more = false;
  m.plan_id = plan_id;
  m.source = source;
  const bool stream = p.method == Method::Wave;
  m.display = stream ? pinarray::plan_t::DISPLAY_RAW : display;
  m.clear_first = !stream && display == pinarray::plan_t::DISPLAY_PROGRESSIVE;
  m.rows = static_cast<int16_t>(p.rows);
  m.cols = static_cast<int16_t>(p.cols);
  m.t_msg_s = 0.0;
  m.start_utime = 0;
  // Setpoints name the module (1 + y * cols + x): right for any node map and for an array
  // split over several daemons, each of which sends only its own modules' items.
  m.addressing = pinarray::plan_t::ADDRESS_MODULE;
  m.num_items = static_cast<int32_t>(p.items.size());
  for (const pa_msg& it : p.items) {
    check_frame(it);  // never publish a frame the daemon would have to clamp
    pinarray::plan_item_t i;
    i.kind = it.kind;
    i.node = it.node;
    i.replace = it.replace != 0;
    for (int k = 0; k < 7; ++k) i.field[k] = k < PA_MAX_FIELDS ? it.f[k] : 0;
    m.items.push_back(i);
  }
  return m;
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

PlanService::PlanService(lcm::LCM& lcm, std::string plan_channel, const std::string& shape_channel)
    : lcm_(lcm), plan_channel_(std::move(plan_channel)) {
  sub_ = lcm_.subscribe(shape_channel, &PlanService::on_request, this);
}

PlanService::~PlanService() {
  if (sub_) lcm_.unsubscribe(sub_);
}

bool PlanService::handle(const pinarray::shape_request_t& r) {
  pinarray::plan_t out;
  try {
    const Request q = from_lcm(r);
    const Plan p = plan(q.shape, q.method, q.options);
    out = to_lcm(p, q.id, q.display, std::string("pinarray-plan ") + method_name(q.method));
  } catch (const std::exception& e) {
    ++rejected_;
    last_error_ = e.what();
    std::fprintf(stderr, "pinarray-plan: request %lld rejected: %s\n",
                 static_cast<long long>(r.request_id), e.what());
    return false;
  }
  lcm_.publish(plan_channel_, &out);
  ++handled_;
  return true;
}

}  // namespace pinarray::planners
