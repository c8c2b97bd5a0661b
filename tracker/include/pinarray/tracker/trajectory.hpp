// Paths for the ball: the paper's rectangle, a circle, a list of waypoints; time -> reference.
#pragma once

#include <memory>  // std::unique_ptr
#include <string>  // std::string
#include <vector>  // std::vector

#include <opencv2/core.hpp>  // cv::Point2d

#include "pinarray/tracker/geometry.hpp"  // ArrayGeometry

namespace pinarray::tracker {

struct RefPoint {
  cv::Point2d p;  // modules
  cv::Point2d v;  // modules/s
  cv::Point2d a;  // modules/s^2
};

class Trajectory {
 public:
  virtual ~Trajectory() = default;
  virtual RefPoint at(double t) const = 0;  // t in seconds from the start
  virtual double length() const = 0;        // modules (one loop, or the whole path)
  virtual double duration() const = 0;      // seconds for one loop (or the whole path)
  virtual bool closed() const = 0;
  // Arc-length position of the path point nearest to p (modules from the start).
  virtual double progress_of(const cv::Point2d& p) const = 0;
  // Distance from p to the path, modules.
  virtual double distance_to(const cv::Point2d& p) const = 0;
  std::vector<cv::Point2d> outline(int n = 400) const;
};

// Constant speed along straight segments (closed: back to the first point).
class Polyline : public Trajectory {
 public:
  Polyline(std::vector<cv::Point2d> pts, double speed, bool closed);
  RefPoint at(double t) const override;
  double length() const override { return cum_.back(); }
  double duration() const override { return length() / speed_; }
  bool closed() const override { return closed_; }
  double progress_of(const cv::Point2d& p) const override;
  double distance_to(const cv::Point2d& p) const override;

 private:
  cv::Point2d point_at(double s) const;
  std::vector<cv::Point2d> pts_;  // closed: first point repeated at the end
  std::vector<double> cum_;       // arc length at each point
  double speed_;
  bool closed_;
};

class Circle : public Trajectory {
 public:
  Circle(cv::Point2d c, double r, double speed) : c_(c), r_(r), speed_(speed) {}
  RefPoint at(double t) const override;
  double length() const override { return 2 * CV_PI * r_; }
  double duration() const override { return length() / speed_; }
  bool closed() const override { return true; }
  double progress_of(const cv::Point2d& p) const override;
  double distance_to(const cv::Point2d& p) const override;

 private:
  cv::Point2d c_;
  double r_, speed_;
};

// The paper's loop scaled to the array: a w x h (modules) rectangle around the array centre,
// run at the paper's 10 cm/s (20 cm in about 2 s) unless speed_mps says otherwise.
std::unique_ptr<Trajectory> paper_rectangle(const ArrayGeometry& g, double w_modules,
                                            double h_modules, double speed_mps = 0.10);
// "rect:W,H", "circle:R", "waypoints:x1,y1;x2,y2;...[;closed]" (modules); speed in m/s.
std::unique_ptr<Trajectory> parse_trajectory(const std::string& spec, const ArrayGeometry& g,
                                             double speed_mps, std::string* err);

}  // namespace pinarray::tracker
