// Where the tracker's plans and status go: LCM (to the daemon), or straight to local modules.
#pragma once

#include <string>  // std::string

#include <lcm/lcm-cpp.hpp>  // lcm::LCM

#include "pinarray/plan_t.hpp"            // pinarray::plan_t
#include "pinarray/tracker/surface.hpp"   // LocalSurface
#include "pinarray/tracker_status_t.hpp"  // pinarray::tracker_status_t

namespace pinarray::tracker {

inline constexpr const char* kPlanChannel = "PINARRAY_PLAN";
inline constexpr const char* kArrayChannel = "PINARRAY_ARRAY";
inline constexpr const char* kStatusChannel = "PINARRAY_TRACKER_STATUS";

class PlanSink {
 public:
  virtual ~PlanSink() = default;
  // False when the plan could not be handed on (the tracker counts it and goes on).
  virtual bool publish(const pinarray::plan_t& p) = 0;
  virtual void status(const pinarray::tracker_status_t&) {}
};

class LcmPlanSink : public PlanSink {
 public:
  LcmPlanSink(lcm::LCM& lcm, std::string plan_channel = kPlanChannel,
              std::string status_channel = kStatusChannel)
      : lcm_(lcm), plan_(std::move(plan_channel)), status_(std::move(status_channel)) {}
  bool publish(const pinarray::plan_t& p) override { return lcm_.publish(plan_, &p) == 0; }
  void status(const pinarray::tracker_status_t& s) override { lcm_.publish(status_, &s); }

 private:
  lcm::LCM& lcm_;
  std::string plan_, status_;
};

// In-process: the plan goes to local simulated modules (after their bus delay).
class LocalPlanSink : public PlanSink {
 public:
  explicit LocalPlanSink(LocalSurface& s) : s_(s) {}
  bool publish(const pinarray::plan_t& p) override {
    s_.submit(p);
    return true;
  }
  void status(const pinarray::tracker_status_t& st) override { last = st; }
  pinarray::tracker_status_t last{};

 private:
  LocalSurface& s_;
};

}  // namespace pinarray::tracker
