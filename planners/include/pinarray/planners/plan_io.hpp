// Plans over LCM: plan_t for the daemon (PINARRAY_PLAN) and the shape_request_t service.
#pragma once

#include <atomic>   // std::atomic
#include <chrono>   // std::chrono::steady_clock, std::chrono::microseconds
#include <cstdint>  // int64_t
#include <map>      // std::map
#include <mutex>    // std::mutex
#include <string>   // std::string
#include <thread>   // std::thread
#include <vector>   // std::vector

#include <lcm/lcm-cpp.hpp>  // lcm::LCM

#include "pinarray/plan_t.hpp"            // pinarray::plan_t
#include "pinarray/planners/planner.hpp"  // Plan
#include "pinarray/shape_request_t.hpp"   // pinarray::shape_request_t
#include "pinarray/stream_ack_t.hpp"      // pinarray::stream_ack_t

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
//
// Over a lossy network (multicast drops datagrams): with acks, an LCM instance not being handled
// elsewhere (not the one whose handler runs the planner), a thread of the streamer reads the
// daemons' receipts (stream_ack_t on <channel>_ACK). It keeps every part, sends again the part a
// daemon reports missing (gap) at once, and the oldest part some daemon that answered still
// lacks (or part 0 while none has answered) when kResendAfter passed since it went (three times,
// then backing off x2 up to 64 ms). finish() waits (at most kFinishWait) until every daemon that
// answered has closed the stream.
class PlanStreamer {
 public:
  // 1 ms: several frames per part at 64x64 (mp2d plans one in ~200 us) so parts cost ~1 % of
  // the planner's time, yet far below any T_msg (0.2 .. 100 ms, 5 ms by default) and below the
  // daemon's 1 Mbit/s drain of ~7 frames/ms: its queue is refilled long before it runs dry.
  static constexpr std::chrono::microseconds kStreamPartInterval{1000};
  // A receipt comes within ~0.1-0.3 ms on one host or a LAN: 0.5 ms without one means the part
  // (or its receipt) was lost. A needless resend costs one datagram (the daemon ignores it).
  static constexpr std::chrono::microseconds kResendAfter{500};
  static constexpr std::chrono::milliseconds kFinishWait{500};

  PlanStreamer(lcm::LCM& lcm, std::string channel, int64_t plan_id, int8_t display,
               std::string source, int rows, int cols, lcm::LCM* acks = nullptr);
  ~PlanStreamer();
  PlanStreamer(const PlanStreamer&) = delete;
  PlanStreamer& operator=(const PlanStreamer&) = delete;
  void frame(const pa_msg& m);
  void finish();  // publishes what is left with more = false; once
  int parts() const { return parts_; }
  int resends() const;  // parts published again
  int frames() const { return first_ + static_cast<int>(pending_.items.size()); }
  int64_t first_publish_utime() const { return first_utime_; }  // wall clock, us
  int64_t last_publish_utime() const { return last_utime_; }
  // After finish(): every daemon that answered closed the stream (true without acks).
  bool confirmed() const { return confirmed_; }

 private:
  using steady = std::chrono::steady_clock;
  void publish(bool more);
  void send(const pinarray::plan_t& part);
  void ack_loop();  // the receipts thread
  void on_ack(const lcm::ReceiveBuffer*, const std::string&, const pinarray::stream_ack_t* a);
  // Under mu_: send the part that starts at item again if its back-off has passed.
  void resend_locked(int32_t item, steady::time_point now);
  void check_timers_locked(steady::time_point now);
  bool all_closed_locked() const;
  lcm::LCM& lcm_;
  std::string channel_;
  pinarray::plan_t pending_;  // the next part: header + the frames not published yet
  int first_ = 0;             // items published so far
  int parts_ = 0;
  bool finished_ = false;
  bool confirmed_ = false;
  steady::time_point last_{};
  int64_t first_utime_ = 0, last_utime_ = 0;
  lcm::LCM* acks_ = nullptr;
  lcm::Subscription* ack_sub_ = nullptr;
  struct Sent {
    pinarray::plan_t part;
    steady::time_point at{};           // last (re)sent
    std::chrono::microseconds wait{};  // until the next resend may go
    int tries = 0;                     // resends so far
  };
  static constexpr std::chrono::microseconds kMaxWait{64000};
  mutable std::mutex mu_;   // sent_, daemons_, resends_: the planner's thread and ack_loop
  std::vector<Sent> sent_;  // every part published, in order (kept until the end)
  struct Receipt {
    int32_t items = 0;
    bool closed = false;
  };
  std::map<std::string, Receipt> daemons_;  // the newest receipt of each daemon that answered
  int resends_ = 0;
  std::atomic<bool> run_acks_{false};
  std::thread ack_thread_;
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
  // acks: a second LCM instance on the same URL for the daemons' stream receipts (lcm's handler
  // runs the planner, so it cannot be handled again from inside it); nullptr: no resends.
  PlanService(lcm::LCM& lcm, std::string plan_channel = kPlanChannel,
              const std::string& shape_channel = kShapeChannel, lcm::LCM* acks = nullptr);
  ~PlanService();
  PlanService(const PlanService&) = delete;
  PlanService& operator=(const PlanService&) = delete;
  long handled() const { return handled_; }
  long rejected() const { return rejected_; }
  const std::string& last_error() const { return last_error_; }
  int last_parts() const { return last_parts_; }      // plan_t messages of the last plan published
  int last_resends() const { return last_resends_; }  // of them, sent again (receipts)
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
  lcm::LCM* acks_ = nullptr;
  std::string plan_channel_;
  lcm::Subscription* sub_ = nullptr;
  long handled_ = 0, rejected_ = 0;
  int last_parts_ = 0;
  int last_resends_ = 0;
  int64_t last_first_utime_ = 0;
  bool streaming_ = true;
  std::string last_error_;
};

}  // namespace pinarray::planners
