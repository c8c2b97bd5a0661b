// SimArray: modules on buses, fixed-step dynamics, event-accurate frame delivery.
#include "pinarray/sim/array.hpp"

#include <algorithm>  // std::min
#include <cmath>      // std::lround
#include <random>     // std::mt19937_64, std::uniform_real_distribution
#include <sstream>    // std::ostringstream
#include <stdexcept>  // std::invalid_argument, std::runtime_error

namespace pinarray::sim {

void shape_for(int n, int& rows, int& cols) {
  if (n < 1) throw std::invalid_argument("array size must be >= 1");
  for (int c = std::min(n, 256); c >= 1; --c) {
    if (n % c == 0 && n / c <= 256) {
      cols = c;
      rows = n / c;
      return;
    }
  }
  throw std::invalid_argument("no rows x cols <= 256 x 256 for N = " + std::to_string(n));
}

SimArray::SimArray(const ArrayConfig& cfg) : cfg_(cfg) {
  const int n = cfg.rows * cfg.cols;
  if (cfg.rows < 1 || cfg.cols < 1 || cfg.rows > 256 || cfg.cols > 256) {
    throw std::invalid_argument("rows and cols must be 1..256");
  }
  if (cfg.max_per_bus < 1 || cfg.max_per_bus > 127) {
    throw std::invalid_argument("max_per_bus must be 1..127 (node ids)");
  }
  int nb = cfg.buses > 0 ? cfg.buses : (n + cfg.max_per_bus - 1) / cfg.max_per_bus;
  per_bus_ = (n + nb - 1) / nb;
  if (per_bus_ > cfg.max_per_bus) {
    throw std::invalid_argument("too few buses: " + std::to_string(per_bus_) +
                                " modules per bus > " + std::to_string(cfg.max_per_bus));
  }
  nb = (n + per_bus_ - 1) / per_bus_;
  const double ms = cfg.dt_s * 1000.0;
  steps_per_tick_ = static_cast<int>(std::lround(kPidPeriodMs / ms));
  if (cfg.dt_s <= 0 || std::abs(steps_per_tick_ * ms - kPidPeriodMs) > 1e-9) {
    throw std::invalid_argument("dt must divide the 16 ms control period");
  }
  dt_ns_ = static_cast<int64_t>(std::llround(cfg.dt_s * 1e9));
  buses_.assign(static_cast<size_t>(nb), CanBus(cfg.bitrate));
  std::mt19937_64 rng(cfg.seed);
  std::uniform_real_distribution<double> x0(cfg.x0_min_mm, cfg.x0_max_mm);
  std::uniform_int_distribution<int> ph(0, steps_per_tick_ - 1);
  for (int i = 0; i < n; ++i) {
    ModuleSetup s;
    s.uid = 0x10000u + static_cast<uint32_t>(i);
    s.node = static_cast<uint8_t>(i % per_bus_ + 1);
    s.col = static_cast<uint8_t>(i % cfg.cols);
    s.row = static_cast<uint8_t>(i / cfg.cols);
    s.cols = static_cast<uint16_t>(cfg.cols);
    s.rows = static_cast<uint16_t>(cfg.rows);
    s.x0_mm = x0(rng);
    const int p = ph(rng);
    s.tick_phase_us = static_cast<int>(p * ms * 1000.0);
    phase_steps_.push_back(p);
    mods_.push_back(std::make_unique<SimModule>(s, cfg.motor, cfg.dt_s));
  }
  for (int b = 0; b < nb; ++b) bus_first_.push_back(b * per_bus_);
  watched_.assign(static_cast<size_t>(n), 0);
}

SimArray::~SimArray() = default;

Placement SimArray::placement(int n) const {
  return {n / per_bus_, static_cast<uint8_t>(n % per_bus_ + 1)};
}

int SimArray::module_at(int bus, int node) const {
  if (bus < 0 || bus >= buses() || node < 1 || node > per_bus_) return -1;
  const int n = bus * per_bus_ + node - 1;
  return n < size() ? n : -1;
}

void SimArray::send(int bus, const pa_frame& f, int64_t t_ns) {
  if (bus < -1 || bus >= buses()) throw std::invalid_argument("no bus " + std::to_string(bus));
  if (bus >= 0) {
    buses_[static_cast<size_t>(bus)].host_send(f, t_ns);
    return;
  }
  for (CanBus& b : buses_) b.host_send(f, t_ns);
}

void SimArray::send(int bus, const pa_msg& m, int64_t t_ns) {
  pa_frame f;
  uint8_t clamped = 0;
  const int st = pa_encode(&m, &f, &clamped);
  if (st != PA_OK) {
    throw std::invalid_argument(std::string("frame ") + pa_kind_name(m.kind) + ": " +
                                pa_status_name(st));
  }
  send(bus, f, t_ns);
}

void SimArray::deliver(int b, const pa_frame& f, int64_t t, int sender) {
  ++delivered_;
  const int first = bus_first_[static_cast<size_t>(b)];
  const int last = std::min(size(), first + per_bus_);
  for (int n = first; n < last; ++n) {
    if (n - first == sender) continue;  // a controller does not receive its own frame
    SimModule& m = *mods_[static_cast<size_t>(n)];
    if (!watched_[static_cast<size_t>(n)]) {
      m.rx(f);
      continue;
    }
    const uint16_t before = m.target_hu();
    if (m.rx(f) && on_target && m.target_hu() != before) on_target(n, t, m.target_hu());
  }
  if (sender != kHost && on_host_rx) on_host_rx(b, f, t);
}

void SimArray::inject(int bus, const pa_frame& f) {
  if (bus < 0 || bus >= buses()) throw std::invalid_argument("no bus " + std::to_string(bus));
  deliver(bus, f, now_, kHost);
}

void SimArray::cancel_pending() {
  for (CanBus& b : buses_) b.drop_host_queue();
}

void SimArray::run_until(int64_t t_ns) {
  std::fill(watched_.begin(), watched_.end(), 0);
  for (int n : watch) {
    if (n >= 0 && n < size()) watched_[static_cast<size_t>(n)] = 1;
  }
  if (!cfg_.dynamics) {
    for (int b = 0; b < buses(); ++b) {
      buses_[static_cast<size_t>(b)].advance(
          t_ns, [&](const pa_frame& f, int64_t t, int s) { deliver(b, f, t, s); });
    }
    now_ = std::max(now_, t_ns);
    return;
  }
  while (now_ + dt_ns_ <= t_ns) {
    const int64_t t1 = now_ + dt_ns_;
    // Actuators over (now, t1] with the commands of the last control period.
    for (auto& m : mods_) m->step_actuator();
    // Frames that completed by t1 are in the cores before a control loop at t1 reads them.
    for (int b = 0; b < buses(); ++b) {
      buses_[static_cast<size_t>(b)].advance(
          t1, [&](const pa_frame& f, int64_t t, int s) { deliver(b, f, t, s); });
    }
    ++step_;
    for (int n = 0; n < size(); ++n) {
      if ((step_ - phase_steps_[static_cast<size_t>(n)]) % steps_per_tick_ != 0) continue;
      txbuf_.clear();
      mods_[static_cast<size_t>(n)]->tick(txbuf_);
      const Placement p = placement(n);
      for (const pa_frame& f : txbuf_) {
        if (on_module_tx) {
          on_module_tx(p.bus, f);
          continue;
        }
        buses_[static_cast<size_t>(p.bus)].module_send(n - bus_first_[static_cast<size_t>(p.bus)],
                                                       f, t1);
      }
    }
    now_ = t1;
    if (on_step) on_step(now_);
  }
}

void SimArray::boot(double settle_s) {
  pa_msg m{};
  m.node = PA_NODE_ALL;
  m.kind = PA_K_CTL_ENABLE;
  send(-1, m, now_);
  m.kind = PA_K_CTL_HOME;
  send(-1, m, now_);
  // Homing at the firmware's homing duty takes at most stroke / speed; then the level.
  const int64_t deadline = now_ + 5000 * kMs;
  for (;;) {
    run_until(now_ + 100 * kMs);
    bool all = true;
    for (auto& mod : mods_) all = all && mod->homed();
    if (all) break;
    if (now_ >= deadline) {
      std::ostringstream os;
      os << "modules not homed after 5 s:";
      for (int n = 0; n < size(); ++n) {
        if (!mods_[static_cast<size_t>(n)]->homed()) os << ' ' << n;
      }
      throw std::runtime_error(os.str());
    }
  }
  run_until(now_ + static_cast<int64_t>(settle_s * 1000.0) * kMs);
}

}  // namespace pinarray::sim
