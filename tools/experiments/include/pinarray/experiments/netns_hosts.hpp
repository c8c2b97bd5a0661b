// Network namespaces standing in for several hosts on one machine: a switch (a Linux bridge), a
// planner host that the calling thread moves into, and N "Pis", each joined to the switch by a
// veth pair with a multicast route, so LCM with ttl=1 crosses the bridge and nothing else.
#pragma once

#include <string>  // std::string
#include <vector>  // std::vector

namespace pinarray::experiments {

class NetnsHosts {
 public:
  // Makes the namespaces with ip(8) and moves the calling thread into the planner host (threads
  // it starts later are there too). Throws std::runtime_error saying why (needs root).
  explicit NetnsHosts(int pis);
  // Moves the thread back to where it was and deletes the namespaces (processes still in one
  // keep it alive until they exit: stop them first).
  ~NetnsHosts();
  NetnsHosts(const NetnsHosts&) = delete;
  NetnsHosts& operator=(const NetnsHosts&) = delete;

  int pis() const { return pis_; }
  // The name of Pi k's namespace (for `ip netns exec NAME ...`).
  std::string pi(int k) const;
  // argv that runs a program on Pi k: {"ip", "netns", "exec", pi(k)}; append the program.
  std::vector<std::string> exec_on(int k) const;

 private:
  std::string base_;  // pa<pid>-
  int pis_ = 0;
  int home_fd_ = -1;  // the thread's namespace before
  std::vector<std::string> made_;
};

}  // namespace pinarray::experiments
