// Local simulated modules (pa_core + actuator), daemon-fed heights, bicubic height sampling.
#include "pinarray/tracker/surface.hpp"

#include <algorithm>  // std::clamp, std::min
#include <cmath>      // std::floor, std::exp, std::abs

#include "pinarray/protocol.h"  // pa_encode, pa_msg

namespace pinarray::tracker {

HeightSample sample_heights(const std::vector<double>& h, int rows, int cols, cv::Point2d p) {
  auto at = [&](int x, int y) {
    x = std::clamp(x, 0, cols - 1);
    y = std::clamp(y, 0, rows - 1);
    return h[static_cast<size_t>(y * cols + x)];
  };
  // Catmull-Rom weights and their derivatives.
  auto w = [](double t, double* wt, double* dw) {
    double t2 = t * t, t3 = t2 * t;
    wt[0] = 0.5 * (-t3 + 2 * t2 - t);
    wt[1] = 0.5 * (3 * t3 - 5 * t2 + 2);
    wt[2] = 0.5 * (-3 * t3 + 4 * t2 + t);
    wt[3] = 0.5 * (t3 - t2);
    dw[0] = 0.5 * (-3 * t2 + 4 * t - 1);
    dw[1] = 0.5 * (9 * t2 - 10 * t);
    dw[2] = 0.5 * (-9 * t2 + 8 * t + 1);
    dw[3] = 0.5 * (3 * t2 - 2 * t);
  };
  double px = std::clamp(p.x, 0.0, cols - 1.0), py = std::clamp(p.y, 0.0, rows - 1.0);
  int x0 = static_cast<int>(std::floor(px)), y0 = static_cast<int>(std::floor(py));
  double wx[4], dwx[4], wy[4], dwy[4];
  w(px - x0, wx, dwx);
  w(py - y0, wy, dwy);
  HeightSample s{0, {0, 0}};
  for (int j = 0; j < 4; ++j)
    for (int i = 0; i < 4; ++i) {
      double v = at(x0 - 1 + i, y0 - 1 + j);
      s.h += wx[i] * wy[j] * v;
      s.grad.x += dwx[i] * wy[j] * v;
      s.grad.y += wx[i] * dwy[j] * v;
    }
  // Beyond the edge modules the surface is flat at the edge height (no slope pushes back).
  if (p.x < 0 || p.x > cols - 1) s.grad.x = 0;
  if (p.y < 0 || p.y > rows - 1) s.grad.y = 0;
  return s;
}

LocalSurface::LocalSurface(ArrayGeometry g, double tau_s, double max_speed_mps, double bus_delay_s)
    : g_(g), tau_(tau_s), vmax_(max_speed_mps / g.stroke_m), delay_(bus_delay_s) {
  core_.resize(static_cast<size_t>(g.rows * g.cols));
  pos_.assign(core_.size(), g.level);
  for (int r = 0; r < g.rows; ++r)
    for (int c = 0; c < g.cols; ++c) {
      pa_core& m = core_[static_cast<size_t>(r * g.cols + c)];
      pa_core_init(&m, static_cast<uint32_t>(r * g.cols + c + 1), 1);
      pa_core_set_geometry(&m, static_cast<uint8_t>(c), static_cast<uint8_t>(r),
                           static_cast<uint16_t>(g.cols), static_cast<uint16_t>(g.rows));
    }
}

void LocalSurface::submit(const pinarray::plan_t& p) {
  // Latest wins: frames of an older plan still waiting are dropped.
  queue_.clear();
  queue_.emplace_back(t_ + delay_, p);
}

std::vector<double> LocalSurface::targets() const {
  std::vector<double> t(core_.size());
  for (size_t i = 0; i < core_.size(); ++i) t[i] = pa_core_target(&core_[i]) / 65536.0;
  return t;
}

std::vector<double> LocalSurface::heights() const {
  return pos_;
}

void LocalSurface::step(double dt) {
  t_ += dt;
  while (!queue_.empty() && queue_.front().first <= t_) {
    const pinarray::plan_t& p = queue_.front().second;
    // The frames exactly as the daemon would put them on the bus, through the real codec.
    std::vector<pa_frame> frames;
    bool ok = true;
    for (const auto& it : p.items) {
      pa_msg m{};
      m.kind = static_cast<uint8_t>(it.kind);
      m.node = static_cast<uint8_t>(it.node);
      m.replace = it.replace ? 1 : 0;
      for (int i = 0; i < PA_MAX_FIELDS; ++i) m.f[i] = it.field[i];
      pa_frame f{};
      uint8_t clamped = 0;
      if (pa_encode(&m, &f, &clamped) != PA_OK) ok = false;  // the daemon rejects, never clamps
      frames.push_back(f);
    }
    if (!ok)
      ++rejected_;
    else
      for (const pa_frame& f : frames) {
        for (pa_core& m : core_) pa_core_handle(&m, &f);
        ++frames_;
      }
    queue_.pop_front();
  }
  // First-order actuator towards the target, speed limited (exact step for the linear part).
  double k = 1.0 - std::exp(-dt / tau_);
  for (size_t i = 0; i < core_.size(); ++i) {
    double target = pa_core_target(&core_[i]) / 65536.0;
    double d = (target - pos_[i]) * k;
    double lim = vmax_ * dt;
    pos_[i] += std::clamp(d, -lim, lim);
  }
}

bool ExternalSurface::on_array_state(const pinarray::array_state_t& s) {
  if (s.rows != g_.rows || s.cols != g_.cols || s.n != g_.rows * g_.cols ||
      static_cast<int>(s.position.size()) != s.n)
    return false;
  std::lock_guard<std::mutex> lk(mu_);
  for (size_t i = 0; i < h_.size(); ++i) h_[i] = s.position[i];
  ++n_;
  return true;
}

std::vector<double> ExternalSurface::heights() const {
  std::lock_guard<std::mutex> lk(mu_);
  return h_;
}

}  // namespace pinarray::tracker
