// The displayed surface the ball rolls on: module heights from local simulated modules (pa_core
// + an actuator model) or from the daemon's array_state_t; sampled smoothly between modules.
#pragma once

#include <cstdint>  // int64_t
#include <deque>    // std::deque
#include <mutex>    // std::mutex
#include <vector>   // std::vector

#include <opencv2/core.hpp>  // cv::Point2d

#include "pinarray/array_state_t.hpp"     // pinarray::array_state_t
#include "pinarray/module_core.h"         // pa_core
#include "pinarray/plan_t.hpp"            // pinarray::plan_t
#include "pinarray/tracker/geometry.hpp"  // ArrayGeometry

namespace pinarray::tracker {

// Height (strokes) and gradient (strokes/module) anywhere over the array: Catmull-Rom bicubic
// through the module heights (C1, so the ball's force is continuous), edge values held.
struct HeightSample {
  double h;
  cv::Point2d grad;
};
HeightSample sample_heights(const std::vector<double>& h, int rows, int cols, cv::Point2d p);

class Surface {
 public:
  virtual ~Surface() = default;
  // Module heights (strokes, raster order), as displayed now.
  virtual std::vector<double> heights() const = 0;
  virtual void step(double dt) = 0;
};

// Local modules: the same pa_core the firmware runs, each with a first-order actuator limited
// to the N20 motor's 125 mm/s. Plans are applied after a bus delay (the daemon's path).
class LocalSurface : public Surface {
 public:
  LocalSurface(ArrayGeometry g, double tau_s = 0.05, double max_speed_mps = 0.125,
               double bus_delay_s = 0.002);
  // Queue a plan: its frames reach the modules bus_delay_s from now (latest plan wins: a newer
  // plan drops the frames of an older one that have not gone out yet).
  void submit(const pinarray::plan_t& p);
  std::vector<double> heights() const override;
  std::vector<double> targets() const;
  void step(double dt) override;
  int64_t frames_applied() const { return frames_; }
  int64_t plans_rejected() const { return rejected_; }

 private:
  ArrayGeometry g_;
  double tau_, vmax_, delay_;
  double t_ = 0;
  std::vector<pa_core> core_;
  std::vector<double> pos_;
  std::deque<std::pair<double, pinarray::plan_t>> queue_;
  int64_t frames_ = 0, rejected_ = 0;
};

// Heights the daemon publishes (array_state_t.position, channel PINARRAY_ARRAY).
class ExternalSurface : public Surface {
 public:
  explicit ExternalSurface(ArrayGeometry g)
      : g_(g), h_(static_cast<size_t>(g.rows * g.cols), g.level) {}
  // False (and nothing changes) if the message's size does not match the array.
  bool on_array_state(const pinarray::array_state_t& s);
  std::vector<double> heights() const override;
  void step(double) override {}
  int64_t messages() const { return n_; }

 private:
  ArrayGeometry g_;
  mutable std::mutex mu_;
  std::vector<double> h_;
  int64_t n_ = 0;
};

}  // namespace pinarray::tracker
