// Fleet: start one pinarrayd per bus with its window of the array, drive them with one plan.
#include "pinarray/experiments/fleet.hpp"

#include <pthread.h>  // pthread_setschedparam, pthread_getschedparam
#include <sched.h>    // SCHED_FIFO, sched_param
#include <unistd.h>   // getpid

#include <algorithm>  // std::min
#include <chrono>     // std::chrono::system_clock, steady_clock
#include <stdexcept>  // std::runtime_error

#include "pinarray/command_t.hpp"  // pinarray::command_t
#include "pinarray/protocol.h"     // PA_LAYOUT_HASH

namespace pinarray::experiments {

namespace {
// Under pinarrayd's sending thread (50) and its simulated bus (51): the daemons come first.
constexpr int kMeasurePriority = 40;

double mono_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

int64_t Fleet::now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string Fleet::prefix(int bus) const {
  return o_.channel + "B" + std::to_string(bus) + "_";
}

Fleet::Fleet(const FleetOptions& o) : o_(o) {
  if (o_.n < 1 || o_.n > o_.rows * o_.cols || o_.max_per_bus < 1 || o_.max_per_bus > 127)
    throw std::runtime_error("fleet: n must be 1..rows*cols, max_per_bus 1..127");
  if (o_.pinarrayd.empty()) o_.pinarrayd = default_pinarrayd();
  // A port of our own: parallel tests and other LCM users do not hear each other. A 2 MB
  // socket buffer per daemon: a plan of 4,096 items is 135 kB of fragments that 38 receivers
  // must each take whole while the host is busy (the OS default, 208 kB here, drops some).
  url_ = "udpm://239.255.76.67:" + std::to_string(21000 + getpid() % 20000) +
         "?ttl=0&recv_buf_size=2097152";
  const int buses = (o_.n + o_.max_per_bus - 1) / o_.max_per_bus;
  if (o_.hosts > 0) {
    if (o_.hosts > buses) throw std::runtime_error("fleet: more hosts than buses");
    hosts_ = std::make_unique<NetnsHosts>(o_.hosts);  // this thread is on the planner host now
    // Namespaces of our own: no other LCM user; ttl=1 so the datagrams cross the bridge.
    url_ = "udpm://239.255.76.67:7667?ttl=1&recv_buf_size=2097152";
  }
  status_.resize(static_cast<size_t>(buses));
  have_status_.assign(static_cast<size_t>(buses), false);
  char tmsg[32];
  std::snprintf(tmsg, sizeof tmsg, "%.6f", o_.t_msg_s);
  for (int b = 0; b < buses; ++b) {
    const int first = 1 + b * o_.max_per_bus;
    const int count = std::min(o_.max_per_bus, o_.n - b * o_.max_per_bus);
    std::vector<std::string> args = {"--bus",          "sim",
                                     "--rows",         std::to_string(o_.rows),
                                     "--cols",         std::to_string(o_.cols),
                                     "--first-module", std::to_string(first),
                                     "--module-count", std::to_string(count),
                                     "--bitrate",      std::to_string(o_.bitrate),
                                     "--t-msg",        tmsg,
                                     "--lcm-url",      url_,
                                     "--prefix",       prefix(b),
                                     "--plan-channel", o_.channel + "PLAN",
                                     "--array-hz",     "0",
                                     "--status-hz",    "5"};
    if (!o_.realtime) args.push_back("--no-realtime");
    if (hosts_) {
      std::vector<std::string> on = hosts_->exec_on(host_of(b));  // ip netns exec <Pi> ...
      on.push_back(o_.pinarrayd);
      on.insert(on.end(), args.begin(), args.end());
      daemons_.push_back(std::make_unique<DaemonProcess>(
          on[0], std::vector<std::string>(on.begin() + 1, on.end())));
    } else {
      daemons_.push_back(std::make_unique<DaemonProcess>(o_.pinarrayd, args));
    }
  }
  if (o_.realtime) {
    // The measuring side keeps up with realtime daemons: with 38 SCHED_FIFO daemons on two
    // cores an ordinary thread that receives their FEEDBACK can be kept off the CPU for seconds
    // and LCM drops what it cannot buffer ("too few FEEDBACK samples"). This thread (it
    // dispatches) and LCM's receive thread (created below, it inherits the policy) run
    // SCHED_FIFO one level under the daemons' senders. After the daemons were spawned: they
    // must not inherit it. Quietly not where not permitted (then the daemons are not either).
    fifo_.enter(kMeasurePriority);
  }
  lcm_ = std::make_unique<lcm::LCM>(url_);
  if (!lcm_->good()) throw std::runtime_error("fleet: LCM could not start on " + url_);
  for (int b = 0; b < buses; ++b) {
    bus_of_prefix_[prefix(b)] = b;
    // Deep queues: LCM keeps 30 messages a subscription by default and drops the rest while
    // this thread is not dispatching. Samples carry the daemon's receive time, so a late
    // dispatch loses nothing.
    lcm_->subscribe(prefix(b) + "STATUS", &Fleet::on_status, this)->setQueueCapacity(1024);
    lcm_->subscribe(prefix(b) + "FEEDBACK", &Fleet::on_feedback, this)->setQueueCapacity(1 << 16);
  }
  const double t_end = mono_s() + o_.start_timeout_s;
  for (;;) {
    pump(0.05);
    int ready = 0;
    {
      std::lock_guard<std::mutex> lk(mu_);
      for (size_t b = 0; b < status_.size(); ++b)
        ready += have_status_[b] && status_[b].queue_depth == 0;
    }
    if (ready == buses) break;
    for (int b = 0; b < buses; ++b) {
      if (!daemons_[static_cast<size_t>(b)]->alive())
        throw std::runtime_error("fleet: pinarrayd of bus " + std::to_string(b) + " exited");
    }
    if (mono_s() > t_end) {
      throw std::runtime_error("fleet: " + std::to_string(buses - ready) + " of " +
                               std::to_string(buses) + " daemons not ready on " + url_);
    }
  }
}

Fleet::~Fleet() {
  stop();
}

void Fleet::FifoScope::enter(int fifo_priority) {
  sched_param old{};
  int pol = 0;
  if (pthread_getschedparam(pthread_self(), &pol, &old) != 0) return;
  sched_param sp{};
  sp.sched_priority = fifo_priority;
  if (pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) != 0) return;
  policy = pol;
  priority = old.sched_priority;
}

Fleet::FifoScope::~FifoScope() {
  if (policy < 0) return;
  sched_param sp{};
  sp.sched_priority = priority;
  pthread_setschedparam(pthread_self(), policy, &sp);
}

int Fleet::stop() {
  int bad = 0;
  for (auto& d : daemons_) bad += d->stop() != 0;
  return bad;
}

int Fleet::host_of(int bus) const {
  // In order: the first buses on host 0, and so on (each Pi has its own daemons).
  return hosts_ ? bus * o_.hosts / static_cast<int>(status_.size()) : 0;
}

std::pair<int, int> Fleet::place(int m) const {
  return {m / o_.max_per_bus, 1 + m % o_.max_per_bus};
}

void Fleet::request_feedback(int m, double period_s) {
  const auto [bus, node] = place(m);
  pinarray::command_t c{};
  c.utime = now_us();
  c.version = pinarray::command_t::VERSION;
  c.layout_hash = static_cast<int32_t>(PA_LAYOUT_HASH);
  c.command = pinarray::command_t::FEEDBACK;
  c.node = static_cast<int16_t>(node);
  c.period_s = period_s;
  lcm_->publish(prefix(bus) + "COMMAND", &c);
}

void Fleet::publish(const pinarray::plan_t& p) {
  lcm_->publish(o_.channel + "PLAN", &p);
}

int Fleet::publish_until_all_have(const pinarray::plan_t& p) {
  int repeats = 0;
  publish(p);
  for (;;) {
    pump(0.25);  // statuses come at 5 Hz
    int have = 0;
    {
      std::lock_guard<std::mutex> lk(mu_);
      for (const pinarray::status_t& s : status_) have += s.current_plan_id == p.plan_id;
    }
    if (have == buses()) return repeats;
    if (now_us() > p.start_utime - 200000) {
      throw std::runtime_error("fleet: " + std::to_string(buses() - have) + " of " +
                               std::to_string(buses()) + " daemons did not get plan " +
                               std::to_string(p.plan_id) + " before its start");
    }
    publish(p);
    ++repeats;
  }
}

void Fleet::pump(double seconds) {
  const double t_end = mono_s() + seconds;
  for (double left = seconds; left > 0; left = t_end - mono_s())
    lcm_->handleTimeout(std::max(1, static_cast<int>(left * 1000)));
}

bool Fleet::pump_until_samples(const std::vector<int>& modules, int64_t t_us, double timeout_s) {
  const double t_end = mono_s() + timeout_s;
  for (;;) {
    bool all = true;
    {
      std::lock_guard<std::mutex> lk(mu_);
      for (int m : modules) {
        const auto it = feedback_.find(place(m));
        all = all && it != feedback_.end() && !it->second.empty() && it->second.back().t_us >= t_us;
      }
    }
    if (all) return true;
    if (mono_s() > t_end) return false;
    pump(0.05);
  }
}

std::vector<FeedbackSample> Fleet::samples(int m) const {
  std::lock_guard<std::mutex> lk(mu_);
  const auto it = feedback_.find(place(m));
  return it == feedback_.end() ? std::vector<FeedbackSample>{} : it->second;
}

void Fleet::clear_samples() {
  std::lock_guard<std::mutex> lk(mu_);
  feedback_.clear();
}

std::vector<pinarray::status_t> Fleet::statuses() const {
  std::lock_guard<std::mutex> lk(mu_);
  return status_;
}

void Fleet::on_status(const lcm::ReceiveBuffer*, const std::string& ch,
                      const pinarray::status_t* s) {
  const auto it = bus_of_prefix_.find(ch.substr(0, ch.size() - 6));  // drop "STATUS"
  if (it == bus_of_prefix_.end()) return;
  std::lock_guard<std::mutex> lk(mu_);
  status_[static_cast<size_t>(it->second)] = *s;
  have_status_[static_cast<size_t>(it->second)] = true;
}

void Fleet::on_feedback(const lcm::ReceiveBuffer*, const std::string& ch,
                        const pinarray::feedback_t* f) {
  const auto it = bus_of_prefix_.find(ch.substr(0, ch.size() - 8));  // drop "FEEDBACK"
  if (it == bus_of_prefix_.end()) return;
  std::lock_guard<std::mutex> lk(mu_);
  feedback_[{it->second, f->node}].push_back(FeedbackSample{f->utime, f->position, f->target});
}

}  // namespace pinarray::experiments
