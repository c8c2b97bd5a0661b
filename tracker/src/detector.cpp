// Ball detection: HSV mask -> outer contours -> per blob: contour moments and a robust circle
// fit; the blob is the ball only if it is round, of the expected size and mostly visible.
#include "pinarray/tracker/detector.hpp"

#include <algorithm>  // std::max, std::min
#include <cmath>      // std::sqrt, std::abs, std::hypot
#include <vector>     // std::vector

#include <opencv2/imgproc.hpp>  // cv::cvtColor, cv::inRange, cv::findContours, cv::moments

namespace pinarray::tracker {

namespace {

// Algebraic (Kasa) circle through points, on coordinates centred at their mean for conditioning.
bool kasa(const std::vector<cv::Point2d>& p, cv::Point2d* c, double* r) {
  if (p.size() < 3) return false;
  cv::Point2d m{0, 0};
  for (const auto& q : p) m += q;
  m *= 1.0 / static_cast<double>(p.size());
  cv::Matx33d A = cv::Matx33d::zeros();
  cv::Vec3d b{0, 0, 0};
  for (const auto& q : p) {
    double x = q.x - m.x, y = q.y - m.y, z = x * x + y * y;
    cv::Vec3d row{x, y, 1.0};
    A += row * row.t();
    b += -z * row;
  }
  cv::Vec3d s;
  if (!cv::solve(A, b, s, cv::DECOMP_CHOLESKY)) return false;
  cv::Point2d cc{-0.5 * s[0], -0.5 * s[1]};
  double rr = cc.dot(cc) - s[2];
  if (rr <= 0) return false;
  *c = cc + m;
  *r = std::sqrt(rr);
  return true;
}

}  // namespace

CircleFit fit_circle_robust(const std::vector<cv::Point>& pts, cv::Point2d offset, double scale) {
  CircleFit f;
  std::vector<cv::Point2d> all;
  all.reserve(pts.size());
  for (const auto& q : pts) all.push_back(cv::Point2d(q.x, q.y) * scale + offset);
  if (all.size() < 12) return f;
  // Start from the circle through 3 rim points that most points agree with (RANSAC): a least
  // squares start over all points would be pulled off by an occluder's straight edge. The
  // triples are spread along the contour and drawn from a fixed seed (reproducible results).
  const double thr = 1.2 + 0.8 * scale;
  const int n = static_cast<int>(all.size());
  cv::RNG rng(0x5eed);
  cv::Point2d c;
  double r = 0;
  int best = -1;
  for (int k = 0; k < 32; ++k) {
    int i0 = rng.uniform(0, n);
    int i1 = (i0 + n / 6 + rng.uniform(0, n / 3 + 1)) % n;
    int i2 = (i1 + n / 6 + rng.uniform(0, n / 3 + 1)) % n;
    cv::Point2d cc;
    double rr;
    if (!kasa({all[static_cast<size_t>(i0)], all[static_cast<size_t>(i1)],
               all[static_cast<size_t>(i2)]},
              &cc, &rr))
      continue;
    int cnt = 0;
    for (const auto& q : all) cnt += std::abs(cv::norm(q - cc) - rr) < thr;
    if (cnt > best) {
      best = cnt;
      c = cc;
      r = rr;
    }
  }
  if (best < 8) return f;
  std::vector<cv::Point2d> in;
  in.reserve(all.size());
  for (int it = 0; it < 3; ++it) {
    in.clear();
    for (const auto& q : all)
      if (std::abs(cv::norm(q - c) - r) < thr) in.push_back(q);
    if (in.size() < 8) return f;
    // Geometric Gauss-Newton on the inliers (the algebraic fit is biased on partial arcs).
    for (int gn = 0; gn < 4; ++gn) {
      cv::Matx33d JtJ = cv::Matx33d::zeros();
      cv::Vec3d Jte{0, 0, 0};
      for (const auto& q : in) {
        cv::Point2d d = q - c;
        double dist = std::max(1e-9, std::hypot(d.x, d.y));
        cv::Vec3d J{-d.x / dist, -d.y / dist, -1.0};
        double e = dist - r;
        JtJ += J * J.t();
        Jte += e * J;
      }
      cv::Vec3d step;
      if (!cv::solve(JtJ, -Jte, step, cv::DECOMP_CHOLESKY)) break;
      c += cv::Point2d(step[0], step[1]);
      r += step[2];
      if (std::abs(step[0]) + std::abs(step[1]) + std::abs(step[2]) < 1e-4) break;
    }
  }
  double ss = 0;
  for (const auto& q : in) {
    double e = cv::norm(q - c) - r;
    ss += e * e;
  }
  f.ok = r > 0;
  f.c = c;
  f.r = r;
  f.inliers = static_cast<int>(in.size());
  f.rms = std::sqrt(ss / static_cast<double>(in.size()));
  return f;
}

Detection BallDetector::detect(const cv::Mat& bgr) const {
  cv::Rect full(0, 0, bgr.cols, bgr.rows);
  if (!p_.coarse_search) return detect_region(bgr, full, 1);
  cv::resize(bgr, small_, cv::Size(bgr.cols / 2, bgr.rows / 2), 0, 0, cv::INTER_NEAREST);
  Detection coarse = detect_region(small_, cv::Rect(0, 0, small_.cols, small_.rows), 2);
  if (!coarse.found) return coarse;
  int m = static_cast<int>(coarse.radius * 1.4) + 8;
  cv::Rect roi(static_cast<int>(coarse.centre.x) - m, static_cast<int>(coarse.centre.y) - m, 2 * m,
               2 * m);
  return detect_in(bgr, roi);
}

Detection BallDetector::detect_in(const cv::Mat& bgr, cv::Rect roi) const {
  roi &= cv::Rect(0, 0, bgr.cols, bgr.rows);
  if (roi.width < 8 || roi.height < 8) {
    Detection d;
    d.reject = "search window outside the image";
    return d;
  }
  return detect_region(bgr, roi, 1);
}

Detection BallDetector::detect_region(const cv::Mat& img, cv::Rect roi, int decimate) const {
  Detection best;
  best.reject = "no blob of the ball's colour";
  cv::cvtColor(img(roi), hsv_, cv::COLOR_BGR2HSV);
  cv::inRange(hsv_, cv::Scalar(p_.hue_lo, p_.sat_min, p_.val_min), cv::Scalar(p_.hue_hi, 255, 255),
              mask_);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(mask_, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  const double sc = decimate;
  const double rmin = p_.radius_min_px, rmax = p_.radius_max_px;
  const double min_area = p_.min_fill * CV_PI * rmin * rmin / (sc * sc);
  double best_score = -1, best_bad = -1;
  for (const auto& ct : contours) {
    if (ct.size() < 12) continue;
    double area = cv::contourArea(ct);
    if (area < min_area) continue;
    ++best.candidates;
    // Offsets put points in full-image pixel coordinates (a decimated pixel i is full pixel 2i).
    cv::Point2d off(roi.x * sc, roi.y * sc);
    CircleFit fit = fit_circle_robust(ct, off, sc);
    std::string why;
    double fill = 0, rim = 0;
    if (!fit.ok) {
      why = "circle fit failed";
    } else {
      double per_pt = cv::arcLength(ct, true) / static_cast<double>(ct.size()) * sc;
      rim = fit.inliers * per_pt / (2 * CV_PI * fit.r);
      fill = area * sc * sc / (CV_PI * fit.r * fit.r);
      // A ball's silhouette never reaches outside its circle (an occluder only removes parts
      // of it): contour points well outside mean another shape (a square, a tool) that only
      // touches a circle along part of its outline.
      double out_thr = fit.r + 2.5 + 1.5 * sc;
      int outside = 0;
      for (const auto& q : ct) outside += cv::norm(cv::Point2d(q) * sc + off - fit.c) > out_thr;
      double out_frac = outside / static_cast<double>(ct.size());
      if (fit.r < rmin || fit.r > rmax)
        why = "radius outside the expected range";
      else if (out_frac > p_.max_outside)
        why = "outline reaches outside the circle";
      else if (fit.rms > p_.max_rms_px * std::max(1.0, sc * 0.75))
        why = "not round (rim RMS)";
      else if (rim < p_.min_rim)
        why = "too little of the rim visible";
      else if (fill < p_.min_fill)
        why = "too little of the disc visible";
      else if (fill > 1.25)
        why = "blob larger than its circle";
    }
    double score = rim * std::min(fill, 1.0);
    if (!why.empty()) {
      if (!best.found && score > best_bad) {
        best_bad = score;
        best.reject = why;
      }
      continue;
    }
    if (score <= best_score) continue;
    best_score = score;
    Detection d;
    d.found = true;
    d.candidates = best.candidates;
    d.radius = fit.r;
    d.fill = fill;
    d.rim = rim;
    d.rms = fit.rms;
    // The contour's area moments give the centre of an unoccluded ball from every rim point
    // with equal weight; once part of the disc is hidden they are pulled towards the visible
    // part, so then the circle fit (which ignores the occluder's edge) gives the centre.
    cv::Moments mo = cv::moments(ct);
    cv::Point2d cm(mo.m10 / mo.m00 * sc + off.x, mo.m01 / mo.m00 * sc + off.y);
    bool whole = fill > 0.9 && rim > 0.9 && cv::norm(cm - fit.c) < std::max(0.5, 0.03 * fit.r);
    d.occluded = !whole;
    d.centre = whole ? cm : fit.c;
    best = d;
  }
  return best;
}

}  // namespace pinarray::tracker
