// Plans over LCM: plan_t for the daemon (PINARRAY_PLAN) and the shape_request_t service.
#pragma once

#include <cstdint>  // int64_t
#include <string>   // std::string

#include <lcm/lcm-cpp.hpp>  // lcm::LCM

#include "pinarray/plan_t.hpp"            // pinarray::plan_t
#include "pinarray/planners/planner.hpp"  // Plan
#include "pinarray/shape_request_t.hpp"   // pinarray::shape_request_t

namespace pinarray::planners {

inline constexpr const char* kPlanChannel = "PINARRAY_PLAN";
inline constexpr const char* kShapeChannel = "PINARRAY_SHAPE";

// The daemon's message for a plan. Throws std::invalid_argument if the plan cannot go to one bus.
pinarray::plan_t to_lcm(const Plan& p, int64_t plan_id, int8_t display, const std::string& source);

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
  std::string last_error_;
};

}  // namespace pinarray::planners
