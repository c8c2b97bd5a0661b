// The planners' fork-join pool: every task once, really on several threads, concurrent callers,
// and a matching pursuit that gives the same result on one thread or several.
#include <gtest/gtest.h>  // TEST, EXPECT_EQ

#include <atomic>  // std::atomic
#include <chrono>  // std::chrono::seconds
#include <random>  // std::mt19937
#include <thread>  // std::thread
#include <vector>  // std::vector

#include "fork_join.hpp"             // fork_join, set_fork_join_threads
#include "pinarray/planners/mp.hpp"  // Mp1D, set_mp_threads

namespace pp = pinarray::planners;
namespace pd = pinarray::planners::detail;

TEST(ForkJoin, EveryTaskRunsOnce) {
  pd::set_fork_join_threads(2);
  for (int n : {0, 1, 2, 7, 1000}) {
    std::vector<std::atomic<int>> hits(static_cast<size_t>(n));
    pd::fork_join(n, [&](int i) { hits[static_cast<size_t>(i)].fetch_add(1); });
    for (int i = 0; i < n; ++i) EXPECT_EQ(hits[static_cast<size_t>(i)].load(), 1) << n << " " << i;
  }
}

// Tasks 0 and 1 wait for each other: they can only both finish if two threads run them at once.
TEST(ForkJoin, TasksRunInParallel) {
  pd::set_fork_join_threads(2);
  std::atomic<int> arrived{0};
  std::atomic<bool> timed_out{false};
  pd::fork_join(2, [&](int) {
    arrived.fetch_add(1);
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (arrived.load() < 2)
      if (std::chrono::steady_clock::now() > until) {
        timed_out = true;
        return;
      }
  });
  EXPECT_FALSE(timed_out.load());
}

// A second caller while a run is in progress runs its own tasks (no waiting, no mixing).
TEST(ForkJoin, ConcurrentCallersEachRunTheirOwnTasks) {
  pd::set_fork_join_threads(2);
  std::atomic<long> sum_a{0}, sum_b{0};
  std::thread other([&] {
    for (int k = 0; k < 200; ++k) pd::fork_join(50, [&](int i) { sum_b += i; });
  });
  for (int k = 0; k < 200; ++k) pd::fork_join(50, [&](int i) { sum_a += i; });
  other.join();
  EXPECT_EQ(sum_a.load(), 200L * 49 * 50 / 2);
  EXPECT_EQ(sum_b.load(), 200L * 49 * 50 / 2);
}

// The blocks are independent: on one thread or several, the same energies bit for bit.
TEST(ForkJoin, MatchingPursuitIsTheSameOnOneOrSeveralThreads) {
  std::mt19937 g(5);
  for (int N : {64, 1023, 4096}) {
    Eigen::VectorXd f(N);
    for (int n = 0; n < N; ++n) f(n) = static_cast<double>(g() % 2001) / 1000.0 - 1.0;
    pp::set_mp_threads(1);
    const pp::MpMatch one = pp::Mp1D(f).match();
    pp::set_mp_threads(3);
    const pp::MpMatch three = pp::Mp1D(f).match();
    EXPECT_EQ(one.energy, three.energy) << N;
    EXPECT_EQ(one.atom.p, three.atom.p) << N;
    EXPECT_EQ(one.atom.xi, three.atom.xi) << N;
  }
  pp::set_mp_threads(2);
}
