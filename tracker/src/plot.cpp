// Path plot (OpenCV drawing): the array's modules, the target path, each run's ball path.
#include <cstdio>  // std::snprintf

#include <opencv2/imgcodecs.hpp>  // cv::imwrite
#include <opencv2/imgproc.hpp>    // cv::polylines, cv::putText, cv::circle

#include "pinarray/tracker/closed_loop_sim.hpp"  // plot_paths, SimResult

namespace pinarray::tracker {

bool plot_paths(const std::string& png, const ArrayGeometry& g,
                const std::vector<cv::Point2d>& path, const std::vector<SimResult*>& runs,
                const std::vector<std::string>& labels, const std::string& title) {
  const int W = 900, H = 960, m = 60;
  const double s = (W - 2.0 * m) / std::max(g.cols - 1, g.rows - 1);
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  // Array y up (row 0 at the bottom), like a plot.
  auto px = [&](cv::Point2d a) {
    return cv::Point(static_cast<int>(m + a.x * s), static_cast<int>(W - m - a.y * s));
  };
  for (int r = 0; r < g.rows; ++r)
    for (int c = 0; c < g.cols; ++c)
      cv::circle(img, px({double(c), double(r)}), 3, {200, 200, 200}, -1);
  auto poly = [&](const std::vector<cv::Point2d>& p, cv::Scalar col, int th) {
    std::vector<cv::Point> q;
    for (const auto& a : p) q.push_back(px(a));
    cv::polylines(img, q, false, col, th, cv::LINE_AA);
  };
  poly(path, {0, 160, 0}, 3);
  const cv::Scalar cols[] = {{200, 60, 0}, {0, 0, 220}, {160, 0, 160}, {0, 140, 200}};
  int y = W + 10;
  cv::putText(img, title, {m, 35}, cv::FONT_HERSHEY_SIMPLEX, 0.7, {0, 0, 0}, 2, cv::LINE_AA);
  cv::putText(img, "target path", {m, y}, cv::FONT_HERSHEY_SIMPLEX, 0.55, {0, 160, 0}, 2,
              cv::LINE_AA);
  for (size_t i = 0; i < runs.size(); ++i) {
    std::vector<cv::Point2d> b;
    for (const auto& smp : runs[i]->trace) b.push_back(smp.ball);
    cv::Scalar c = cols[i % 4];
    poly(b, c, 2);
    char txt[256];
    std::snprintf(txt, sizeof txt,
                  "%s: rms err %.2f mod (%.1f mm), max %.2f, path dev rms %.2f, loops %.2f",
                  labels[i].c_str(), runs[i]->rms_error, runs[i]->rms_error * g.pitch_m * 1000,
                  runs[i]->max_error, runs[i]->rms_path_dist, runs[i]->loops_done);
    y += 24;
    cv::putText(img, txt, {m, y}, cv::FONT_HERSHEY_SIMPLEX, 0.5, c, 1, cv::LINE_AA);
  }
  return cv::imwrite(png, img);
}

}  // namespace pinarray::tracker
