// The paper's two delay experiments (Sec. IV-A, Fig. 4 and 6) on the simulated array.
#pragma once

#include <cstdint>     // uint64_t, int64_t
#include <functional>  // std::function
#include <string>      // std::string
#include <vector>      // std::vector

#include <nlohmann/json.hpp>  // nlohmann::json

#include "pinarray/protocol.h"  // pa_msg

namespace pinarray::experiments {

enum class DelayKind {
  Binary,  // refresh between the uniform patterns 0 and 1: delay of the computed input (Fig. 4)
  Wave     // traveling wave f_n = sin(k_N x_n - v t): delay of the shaft positions (Fig. 6)
};
// Latched: the sequential setpoints under CLEAR(hold), then one LATCH (binary refresh only):
// every module of every bus changes together.
enum class SendMethod { Sequential, Broadcast, Latched };
// Where the array runs. InProcess: the simulator's buses and N20 motor model in simulated time.
// Daemons: one pinarrayd per bus (--bus sim, first-order actuators) in real time, all driven by
// one plan over LCM with a shared start (plan_t.start_utime, ADDRESS_MODULE); positions of the
// first and last module from their FEEDBACK frames every 10 ms.
enum class Backend { InProcess, Daemons };
const char* kind_name(DelayKind k);
const char* method_name(SendMethod m);
const char* backend_name(Backend b);

// Progress: what is running, how many points are done of how many.
using Progress = std::function<void(const std::string& what, int done, int total)>;

struct DelayOptions {
  DelayKind kind = DelayKind::Wave;
  std::vector<SendMethod> methods{SendMethod::Sequential, SendMethod::Broadcast};
  std::vector<int> n_list{2, 4, 8, 16};
  std::vector<double> t_msg_s{0.005};
  // Binary: each pattern is held for N x T_msg (the sequential sweep's length, for both methods);
  // cycles full 0 -> 1 -> 0 periods; pattern 1 = binary_height strokes above the level.
  int cycles = 20;
  double binary_height = 0.25;
  // Wave: period T, amplitude (strokes around the level); one period to settle, then `windows`
  // periods, each giving one delay (the paper averages >= 6).
  double wave_period_s = 3.0;
  double wave_amplitude = 0.4;
  int windows = 6;
  // Sequential points whose predicted delay exceeds this fraction of T are not measured: the
  // delay of a periodic signal is only defined modulo T (and N T_msg >= T is no wave any more).
  double max_tau_fraction = 0.8;
  int max_per_bus = 110;  // modules per bus: a new bus every 110 modules
  int64_t bitrate = 1000000;
  uint64_t seed = 1;
  Backend backend = Backend::InProcess;
  std::string pinarrayd;         // Daemons: the binary (empty: this build's, else from PATH)
  bool daemons_realtime = true;  // Daemons: SCHED_FIFO in each when permitted
  // Daemons: 0 on this host's loopback; H > 0 spread over H network namespaces ("Pis", joined by
  // a bridge; FleetOptions::hosts; root only).
  int hosts = 0;
};

struct DelayPoint {
  DelayKind kind = DelayKind::Wave;
  SendMethod method = SendMethod::Broadcast;
  int n = 0;
  int buses = 0;
  double t_msg_s = 0;
  bool measured = false;
  std::string note;       // why not measured
  double tau_s = 0;       // normalized cross-correlation over the whole record
  double tau_mean_s = 0;  // mean and standard deviation of the per-window delays
  double tau_std_s = 0;
  int windows = 0;
  double ncc_peak = 0;
  // Wave: the delay of the wave's fundamental (cross-spectrum phase at 1/T, the branch nearest
  // tau_s). The paper's prediction is this; NCC follows it while the display is a smooth wave,
  // and departs from it once the sequential refresh N T_msg is a sizeable part of T (the
  // staircase's sampling images shift the correlation peak).
  double tau_phase_s = 0;
  double refresh_s = 0;    // how often one module gets a new value: T_msg (broadcast), N T_msg
  double predicted_s = 0;  // paper: T_msg (N - 1) or 0; T/4 + T_msg (N - 1) or T/4
  double sim_s = 0;        // simulated seconds
  double wall_s = 0;       // wall-clock seconds it took
  int64_t frames = 0;      // frames delivered on all buses
  Backend backend = Backend::InProcess;
  int64_t late_starts = 0;      // daemons: plans that reached a daemon after their shared start
  int64_t deadline_misses = 0;  // daemons: summed over the daemons
  int64_t catch_up_frames = 0;  // daemons: frames sent early to regain the shared timeline
  int plan_repeats = 0;         // daemons: plans published again because a daemon had missed them
};

struct AlphaFit {
  SendMethod method;
  double t_msg_s;
  double alpha;  // slope of log tau vs log N (least squares)
  int points;
};

struct DelayResult {
  DelayOptions options;
  std::vector<DelayPoint> points;
  std::vector<AlphaFit> alpha;  // per method and T_msg with >= 2 measured points, tau > 0
};

// One frame of an experiment: the message, and the module (0-based raster index) a setpoint is
// for, -1 for a broadcast frame. The backend maps the module to its bus and node.
struct DelayFrame {
  pa_msg msg;
  int module;
};
// The binary refresh to pattern v (strokes above the level): one DCT term (broadcast) or one
// setpoint per module in module order (sequential, latched); latch_frames adds the latched
// plan's CLEAR(hold) and LATCH (a daemon adds them itself for plan_t.DISPLAY_LATCHED).
std::vector<DelayFrame> binary_frames(SendMethod m, int n, double v, bool latch_frames);
// Frame j of the traveling wave at T_msg: T_WAVE (broadcast) or module j mod N's setpoint.
DelayFrame wave_frame(const DelayOptions& o, SendMethod m, int n, double t_msg, int64_t j);
// The daemons backend's two experiments (delay_daemons.cpp).
DelayPoint run_binary_daemons(const DelayOptions& o, SendMethod m, int n, double t_msg_s);
DelayPoint run_wave_daemons(const DelayOptions& o, SendMethod m, int n, double t_msg_s);

// Predicted delay of the paper for a point.
double predicted_delay(DelayKind k, SendMethod m, int n, double t_msg_s, double wave_period_s);
// One point (N, T_msg, method) on its own simulated array.
DelayPoint run_delay_point(const DelayOptions& o, SendMethod m, int n, double t_msg_s);
// Every (method, T_msg, N) of the options; the callback hears about each point as it starts.
DelayResult run_delay_experiment(const DelayOptions& o, const Progress& progress = {});
// log tau = alpha log N + c over the points (tau > 0), least squares.
double fit_alpha(const std::vector<int>& n, const std::vector<double>& tau);

nlohmann::json to_json(const DelayResult& r);
// A fixed-width table, one row a point, then the alpha fits.
std::string to_table(const DelayResult& r);

}  // namespace pinarray::experiments
