// Reference paths at constant speed: polyline (rectangle, waypoints) and circle.
#include "pinarray/tracker/trajectory.hpp"

#include <algorithm>  // std::upper_bound, std::min, std::max
#include <cmath>      // std::fmod, std::atan2, std::cos, std::sin
#include <sstream>    // std::istringstream

namespace pinarray::tracker {

std::vector<cv::Point2d> Trajectory::outline(int n) const {
  std::vector<cv::Point2d> o;
  for (int i = 0; i <= n; ++i) o.push_back(at(duration() * i / n).p);
  return o;
}

Polyline::Polyline(std::vector<cv::Point2d> pts, double speed, bool closed)
    : pts_(std::move(pts)), speed_(speed), closed_(closed) {
  if (closed_ && !pts_.empty()) pts_.push_back(pts_.front());
  cum_.push_back(0);
  for (size_t i = 1; i < pts_.size(); ++i)
    cum_.push_back(cum_.back() + cv::norm(pts_[i] - pts_[i - 1]));
}

cv::Point2d Polyline::point_at(double s) const {
  if (pts_.size() == 1) return pts_[0];
  size_t i = static_cast<size_t>(std::upper_bound(cum_.begin(), cum_.end(), s) - cum_.begin());
  i = std::min(std::max<size_t>(i, 1), pts_.size() - 1);
  double seg = cum_[i] - cum_[i - 1];
  double f = seg > 0 ? (s - cum_[i - 1]) / seg : 0;
  return pts_[i - 1] + (pts_[i] - pts_[i - 1]) * f;
}

RefPoint Polyline::at(double t) const {
  RefPoint r;
  double L = length();
  double s = speed_ * std::max(0.0, t);
  if (closed_ && L > 0)
    s = std::fmod(s, L);
  else if (s >= L) {
    r.p = pts_.back();
    return r;  // at rest at the end
  }
  r.p = point_at(s);
  size_t i = static_cast<size_t>(std::upper_bound(cum_.begin(), cum_.end(), s) - cum_.begin());
  i = std::min(std::max<size_t>(i, 1), pts_.size() - 1);
  cv::Point2d d = pts_[i] - pts_[i - 1];
  double n = cv::norm(d);
  if (n > 0) r.v = d * (speed_ / n);
  return r;
}

namespace {
// Nearest point on segment ab to p: (distance, fraction along).
std::pair<double, double> seg_nearest(cv::Point2d a, cv::Point2d b, cv::Point2d p) {
  cv::Point2d d = b - a;
  double l2 = d.dot(d);
  double f = l2 > 0 ? std::clamp((p - a).dot(d) / l2, 0.0, 1.0) : 0.0;
  return {cv::norm(a + d * f - p), f};
}
}  // namespace

double Polyline::progress_of(const cv::Point2d& p) const {
  double best = 1e300, s = 0;
  for (size_t i = 1; i < pts_.size(); ++i) {
    auto [d, f] = seg_nearest(pts_[i - 1], pts_[i], p);
    if (d < best) {
      best = d;
      s = cum_[i - 1] + f * (cum_[i] - cum_[i - 1]);
    }
  }
  return s;
}

double Polyline::distance_to(const cv::Point2d& p) const {
  double best = pts_.size() == 1 ? cv::norm(p - pts_[0]) : 1e300;
  for (size_t i = 1; i < pts_.size(); ++i)
    best = std::min(best, seg_nearest(pts_[i - 1], pts_[i], p).first);
  return best;
}

RefPoint Circle::at(double t) const {
  double w = speed_ / r_, a = w * t;
  RefPoint r;
  r.p = c_ + cv::Point2d(std::cos(a), std::sin(a)) * r_;
  r.v = cv::Point2d(-std::sin(a), std::cos(a)) * speed_;
  r.a = -(r.p - c_) * (w * w);
  return r;
}

double Circle::progress_of(const cv::Point2d& p) const {
  double a = std::atan2(p.y - c_.y, p.x - c_.x);
  if (a < 0) a += 2 * CV_PI;
  return a * r_;
}

double Circle::distance_to(const cv::Point2d& p) const {
  return std::abs(cv::norm(p - c_) - r_);
}

std::unique_ptr<Trajectory> paper_rectangle(const ArrayGeometry& g, double w, double h,
                                            double speed_mps) {
  double cx = g.cx(), cy = g.cy();
  std::vector<cv::Point2d> pts{{cx - w / 2, cy - h / 2},
                               {cx + w / 2, cy - h / 2},
                               {cx + w / 2, cy + h / 2},
                               {cx - w / 2, cy + h / 2}};
  return std::make_unique<Polyline>(pts, speed_mps / g.pitch_m, true);
}

std::unique_ptr<Trajectory> parse_trajectory(const std::string& spec, const ArrayGeometry& g,
                                             double speed_mps, std::string* err) {
  auto colon = spec.find(':');
  std::string kind = spec.substr(0, colon),
              args = colon == std::string::npos ? "" : spec.substr(colon + 1);
  const double v = speed_mps / g.pitch_m;
  auto inside = [&](cv::Point2d p) {
    return p.x >= 0 && p.y >= 0 && p.x <= g.cols - 1 && p.y <= g.rows - 1;
  };
  if (speed_mps <= 0 || speed_mps > 2) {
    *err = "speed must be in (0, 2] m/s";
    return nullptr;
  }
  if (kind == "rect") {
    double w = 0, h = 0;
    char comma = 0;
    std::istringstream is(args);
    if (!(is >> w >> comma >> h) || comma != ',' || w <= 0 || h <= 0 || w > g.cols - 1 ||
        h > g.rows - 1) {
      *err = "rect:W,H needs 0 < W <= cols-1 and 0 < H <= rows-1 (modules), got '" + args + "'";
      return nullptr;
    }
    return paper_rectangle(g, w, h, speed_mps);
  }
  if (kind == "circle") {
    double r = 0;
    std::istringstream is(args);
    if (!(is >> r) || r <= 0 || 2 * r > std::min(g.cols, g.rows) - 1) {
      *err = "circle:R needs 0 < 2R <= min(rows, cols) - 1 (modules), got '" + args + "'";
      return nullptr;
    }
    return std::make_unique<Circle>(cv::Point2d(g.cx(), g.cy()), r, v);
  }
  if (kind == "waypoints") {
    std::vector<cv::Point2d> pts;
    bool closed = false;
    std::istringstream is(args);
    std::string item;
    while (std::getline(is, item, ';')) {
      if (item == "closed") {
        closed = true;
        continue;
      }
      double x, y;
      char comma = 0;
      std::istringstream ps(item);
      if (!(ps >> x >> comma >> y) || comma != ',' || !inside({x, y})) {
        *err = "waypoint '" + item + "' is not x,y inside the array";
        return nullptr;
      }
      pts.push_back({x, y});
    }
    if (pts.size() < 2) {
      *err = "waypoints: need at least 2 points";
      return nullptr;
    }
    return std::make_unique<Polyline>(pts, v, closed);
  }
  *err = "unknown trajectory '" + kind + "' (rect:W,H circle:R waypoints:x,y;x,y[;closed])";
  return nullptr;
}

}  // namespace pinarray::tracker
