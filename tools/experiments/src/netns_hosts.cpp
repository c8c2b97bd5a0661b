// NetnsHosts: a bridge, a planner namespace and N Pi namespaces, made and removed with ip(8).
#include "pinarray/experiments/netns_hosts.hpp"

#include <fcntl.h>   // open, O_RDONLY
#include <sched.h>   // setns, CLONE_NEWNET
#include <unistd.h>  // getpid, geteuid, close

#include <cerrno>     // errno
#include <cstdlib>    // std::system
#include <cstring>    // std::strerror
#include <stdexcept>  // std::runtime_error

namespace pinarray::experiments {

namespace {
void run(const std::string& cmd) {
  if (std::system((cmd + " >/dev/null 2>&1").c_str()) != 0)
    throw std::runtime_error("netns hosts: '" + cmd + "' failed");
}
}  // namespace

NetnsHosts::NetnsHosts(int pis) : base_("pa" + std::to_string(getpid()) + "-"), pis_(pis) {
  if (geteuid() != 0) throw std::runtime_error("netns hosts: needs root (ip netns, veth, bridge)");
  if (pis < 1 || pis > 200) throw std::runtime_error("netns hosts: 1..200 Pis");
  try {
    const std::string sw = base_ + "sw";
    run("ip netns add " + sw);
    made_.push_back(sw);
    run("ip -n " + sw + " link add br0 type bridge mcast_snooping 0");
    run("ip -n " + sw + " link set br0 up");
    std::vector<std::string> hosts = {base_ + "plan"};
    for (int k = 0; k < pis; ++k) hosts.push_back(pi(k));
    for (size_t h = 0; h < hosts.size(); ++h) {
      const std::string& ns = hosts[h];
      const std::string port = "v" + std::to_string(h);
      run("ip netns add " + ns);
      made_.push_back(ns);
      run("ip -n " + ns + " link set lo up");
      run("ip -n " + sw + " link add " + port + " type veth peer name eth0 netns " + ns);
      run("ip -n " + sw + " link set " + port + " master br0 up");
      run("ip -n " + ns + " addr add 10.77." + std::to_string(h / 250) + "." +
          std::to_string(1 + h % 250) + "/16 dev eth0");
      run("ip -n " + ns + " link set eth0 up multicast on");
      // LCM's group goes out (and is heard) on the veth: the bridge is the only way off a host.
      run("ip -n " + ns + " route add 224.0.0.0/4 dev eth0");
    }
    home_fd_ = open("/proc/thread-self/ns/net", O_RDONLY | O_CLOEXEC);
    const int plan_fd = open(("/run/netns/" + base_ + "plan").c_str(), O_RDONLY | O_CLOEXEC);
    if (home_fd_ < 0 || plan_fd < 0 || setns(plan_fd, CLONE_NEWNET) != 0) {
      const std::string why = std::strerror(errno);
      if (plan_fd >= 0) close(plan_fd);
      throw std::runtime_error("netns hosts: could not enter the planner namespace: " + why);
    }
    close(plan_fd);
  } catch (...) {
    for (const std::string& ns : made_)
      (void)std::system(("ip netns del " + ns + " >/dev/null 2>&1").c_str());
    if (home_fd_ >= 0) close(home_fd_);
    throw;
  }
}

NetnsHosts::~NetnsHosts() {
  if (home_fd_ >= 0) {
    (void)setns(home_fd_, CLONE_NEWNET);
    close(home_fd_);
  }
  for (const std::string& ns : made_)
    (void)std::system(("ip netns del " + ns + " >/dev/null 2>&1").c_str());
}

std::string NetnsHosts::pi(int k) const {
  return base_ + "pi" + std::to_string(k);
}

std::vector<std::string> NetnsHosts::exec_on(int k) const {
  return {"ip", "netns", "exec", pi(k)};
}

}  // namespace pinarray::experiments
