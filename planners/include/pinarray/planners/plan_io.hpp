// Plans over LCM: plan_t for the daemon (PINARRAY_PLAN) and the shape_request_t service.
#pragma once

#include <chrono>   // std::chrono::steady_clock, std::chrono::microseconds
#include <cstdint>  // int64_t
#include <string>   // std::string
#include <vector>   // std::vector

#include <lcm/lcm-cpp.hpp>  // lcm::LCM

#include "pinarray/plan_t.hpp"            // pinarray::plan_t
#include "pinarray/planners/planner.hpp"  // Plan
#include "pinarray/shape_request_t.hpp"   // pinarray::shape_request_t

namespace pinarray::planners {

inline constexpr const char* kPlanChannel = "PINARRAY_PLAN";
inline constexpr const char* kShapeChannel = "PINARRAY_SHAPE";

// The daemon's message for a plan. Throws std::invalid_argument if the plan cannot go to one bus.
pinarray::plan_t to_lcm(const Plan& p, int64_t plan_id, int8_t display, const std::string& source);

// Streams one plan to the daemon while it is planned (plan_t.first_item, more): part 0 as soon
// as the first frame exists, then a part whenever kStreamPartInterval has passed since the last
// publish, and a last part (more = false, possibly empty) from finish(). frame() is
// Options::on_frame: it runs on the planner's thread and publishes from there (one LCM
// datagram, some 10 us, per part). A streamer that is destroyed without finish() closes the
// stream with an empty last part, so the daemon does not wait for its timeout.
class PlanStreamer {
 public:
  // 1 ms: several frames per part at 64x64 (mp2d plans one in ~200 us) so parts cost ~1 % of
  // the planner's time, yet far below any T_msg (0.2 .. 100 ms, 5 ms by default) and below the
  // daemon's 1 Mbit/s drain of ~7 frames/ms: its queue is refilled long before it runs dry.
  static constexpr std::chrono::microseconds kStreamPartInterval{1000};

  PlanStreamer(lcm::LCM& lcm, std::string channel, int64_t plan_id, int8_t display,
               std::string source, int rows, int cols);
  ~PlanStreamer();
  PlanStreamer(const PlanStreamer&) = delete;
  PlanStreamer& operator=(const PlanStreamer&) = delete;
  void frame(const pa_msg& m);
  void finish();  // publishes what is left with more = false; once
  int parts() const { return parts_; }
  int frames() const { return first_ + static_cast<int>(pending_.items.size()); }
  int64_t first_publish_utime() const { return first_utime_; }  // wall clock, us
  int64_t last_publish_utime() const { return last_utime_; }

 private:
  void publish(bool more);
  lcm::LCM& lcm_;
  std::string channel_;
  pinarray::plan_t pending_;  // the next part: header + the frames not published yet
  int first_ = 0;             // items published so far
  int parts_ = 0;
  bool finished_ = false;
  std::chrono::steady_clock::time_point last_{};
  int64_t first_utime_ = 0, last_utime_ = 0;
};

// Plan a streams_frames(method) with o.on_frame going to st, then finish st; checks the
// streamed frames are the plan's items. Throws std::invalid_argument for another method; if
// planning throws, st's destructor closes the stream with an empty last part.
Plan plan_and_stream(const Shape& shape, Method method, Options o, PlanStreamer& st);

struct Request {
  Shape shape;
  Method method = Method::Dct2d;
  Options options;
  int8_t display = pinarray::plan_t::DISPLAY_PROGRESSIVE;
  int64_t id = 0;
};
// Validate and convert a shape request; throws std::invalid_argument saying what is wrong.
Request from_lcm(const pinarray::shape_request_t& r);

// Subscribes to shape requests and publishes a plan for each valid one (nothing for a bad one).
// mp, mp2d and rbf plans are streamed (PlanStreamer) so their first frames reach the bus while
// the rest is planned; the other methods' plans go whole (more = false).
class PlanService {
 public:
  PlanService(lcm::LCM& lcm, std::string plan_channel = kPlanChannel,
              const std::string& shape_channel = kShapeChannel);
  ~PlanService();
  PlanService(const PlanService&) = delete;
  PlanService& operator=(const PlanService&) = delete;
  long handled() const { return handled_; }
  long rejected() const { return rejected_; }
  const std::string& last_error() const { return last_error_; }
  int last_parts() const { return last_parts_; }  // plan_t messages of the last plan published
  // Wall clock (us) when the last plan's first (or only) plan_t was published.
  int64_t last_first_publish_utime() const { return last_first_utime_; }
  // false: every plan goes whole, as before streaming (benchmarks compare the two).
  void set_streaming(bool on) { streaming_ = on; }
  // Plan one request and publish it; returns false (and publishes nothing) for a bad request.
  bool handle(const pinarray::shape_request_t& r);

 private:
  void on_request(const lcm::ReceiveBuffer*, const std::string&,
                  const pinarray::shape_request_t* r) {
    handle(*r);
  }
  lcm::LCM& lcm_;
  std::string plan_channel_;
  lcm::Subscription* sub_ = nullptr;
  long handled_ = 0, rejected_ = 0;
  int last_parts_ = 0;
  int64_t last_first_utime_ = 0;
  bool streaming_ = true;
  std::string last_error_;
};

}  // namespace pinarray::planners
