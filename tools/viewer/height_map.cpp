// Height-map rendering with OpenCV (colormap, labels, error statistics).
#include "height_map.hpp"

#include <algorithm>  // std::max, std::clamp
#include <cmath>      // std::abs, std::isfinite
#include <cstdio>     // std::snprintf
#include <vector>     // std::vector

#include <opencv2/imgproc.hpp>  // cv::applyColorMap, cv::putText, cv::resize

namespace pinarray::viewer {

namespace {
cv::Mat panel(const std::vector<float>& h, int rows, int cols, int cell, const char* title) {
  cv::Mat g(rows, cols, CV_8UC1);
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      const float v = h[static_cast<size_t>(y * cols + x)];
      g.at<uint8_t>(y, x) =
          static_cast<uint8_t>(std::isfinite(v) ? std::clamp(v, 0.0f, 1.0f) * 255.0f + 0.5f : 0);
    }
  }
  cv::Mat big, col;
  cv::resize(g, big, cv::Size(cols * cell, rows * cell), 0, 0, cv::INTER_NEAREST);
  cv::applyColorMap(big, col, cv::COLORMAP_VIRIDIS);
  cv::Mat out(col.rows + 24, std::max(col.cols, 160), CV_8UC3, cv::Scalar(255, 255, 255));
  col.copyTo(out(cv::Rect(0, 24, col.cols, col.rows)));
  cv::putText(out, title, cv::Point(4, 17), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1,
              cv::LINE_AA);
  return out;
}
}  // namespace

cv::Mat render(const pinarray::array_state_t& s, int cell) {
  const auto n = static_cast<size_t>(std::max(0, s.n));
  if (s.rows < 1 || s.cols < 1 || static_cast<size_t>(s.rows) * static_cast<size_t>(s.cols) != n ||
      s.target.size() != n || s.predicted.size() != n || s.position.size() != n) {
    cv::Mat bad(120, 360, CV_8UC3, cv::Scalar(0, 0, 200));
    cv::putText(bad, "bad frame: rows x cols != n", cv::Point(8, 64), cv::FONT_HERSHEY_SIMPLEX, 0.6,
                cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
    return bad;
  }
  cell = std::max(4, std::min(cell, 1024 / std::max<int>(s.cols, s.rows)));
  const cv::Mat a = panel(s.target, s.rows, s.cols, cell, "target");
  const cv::Mat b = panel(s.predicted, s.rows, s.cols, cell, "predicted");
  const cv::Mat c = panel(s.position, s.rows, s.cols, cell, "simulated");
  double max_dev = 0, sum = 0;
  for (size_t i = 0; i < n; ++i) {
    const double d = std::abs(static_cast<double>(s.position[i]) - s.target[i]);
    max_dev = std::max(max_dev, d);
    sum += d * d;
  }
  cv::Mat row;
  cv::hconcat(std::vector<cv::Mat>{a, b, c}, row);
  cv::Mat out(row.rows + 22, row.cols, CV_8UC3, cv::Scalar(255, 255, 255));
  row.copyTo(out(cv::Rect(0, 0, row.cols, row.rows)));
  char buf[160];
  std::snprintf(buf, sizeof buf, "%dx%d  |simulated - target|: max %.2f mm, rms %.2f mm", s.rows,
                s.cols, max_dev * 70.0, std::sqrt(sum / static_cast<double>(n)) * 70.0);
  cv::putText(out, buf, cv::Point(4, row.rows + 16), cv::FONT_HERSHEY_SIMPLEX, 0.45,
              cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  return out;
}

}  // namespace pinarray::viewer
