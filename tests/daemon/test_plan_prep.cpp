// The plan worker on its own: validated plans come back in the order pushed and equal to
// validating the same bytes in place; rejects are reported and free their job; a full pool
// refuses without taking anything; the plan a result replaced is freed by the worker.
#include <gtest/gtest.h>  // TEST, EXPECT_*, ASSERT_*
#include <poll.h>         // poll, pollfd, POLLIN

#include <cstring>  // std::memcmp
#include <mutex>    // std::mutex
#include <string>   // std::string
#include <vector>   // std::vector

#include "plan_prep.hpp"      // PlanPrep, PrepJob
#include "plan_validate.hpp"  // plan_from_bytes
#include "test_helpers.hpp"   // testing_pa::plan, item, bytes

using namespace pinarrayd;

namespace {

std::vector<uint8_t> plan_bytes(int items, int64_t id) {
  std::vector<pinarray::plan_item_t> v;
  for (int i = 0; i < items; ++i)
    v.push_back(testing_pa::item(PA_K_T_RBF, 0, {1000 + 7 * i, 2000 + i, 64, 64}));
  return testing_pa::bytes(testing_pa::plan(v, 0, false, id));
}

// The next ready job: waits on the ready descriptor (a hang guard of 20 s, not a bound).
PrepJob* next_ready(PlanPrep& p) {
  for (int i = 0; i < 200; ++i) {
    if (PrepJob* j = p.pop_ready()) return j;
    pollfd fd{p.ready_fd(), POLLIN, 0};
    (void)poll(&fd, 1, 100);
  }
  return nullptr;
}

// Push once a job is free (the worker returns jobs as it goes): a hang guard of 20 s.
bool push_when_free(PlanPrep& p, const std::vector<uint8_t>& b, uint64_t tag) {
  for (int k = 0; k < 2000; ++k) {
    if (p.push(b.data(), b.size(), tag, 0, 0)) return true;
    pollfd none{-1, 0, 0};
    (void)poll(&none, 1, 10);
  }
  return false;
}

struct Rejects {
  std::mutex mu;
  std::vector<std::string> got;
  std::function<void(const std::string&)> fn() {
    return [this](const std::string& why) {
      std::lock_guard<std::mutex> lk(mu);
      got.push_back(why);
    };
  }
};

}  // namespace

TEST(PlanPrep, PlansComeBackInTheOrderPushedAndEqualToValidatingInPlace) {
  const Layout layout = Layout::raster(4, 4);
  Rejects rej;
  PlanPrep prep(layout, rej.fn(), 4, max_plan_wire_bytes());
  prep.start();
  // More plans than jobs, of mixed sizes: the producer refills from the pool as results return.
  const int kPlans = 60;
  int pushed = 0, popped = 0;
  while (popped < kPlans) {
    while (pushed < kPlans) {
      const std::vector<uint8_t> b = plan_bytes(pushed % 3 == 0 ? 700 : 1 + pushed, 100 + pushed);
      if (!prep.push(b.data(), b.size(), static_cast<uint64_t>(pushed), 0, 0)) break;
      ++pushed;
    }
    if (pushed == popped) {
      // Nothing in flight and no job free: the worker has not cleaned the returned ones yet.
      pollfd none{-1, 0, 0};
      (void)poll(&none, 1, 1);
      continue;
    }
    PrepJob* j = next_ready(prep);
    ASSERT_NE(j, nullptr) << "no result after 20 s";
    ASSERT_EQ(j->tag, static_cast<uint64_t>(popped)) << "out of order";
    const std::vector<uint8_t> b = plan_bytes(popped % 3 == 0 ? 700 : 1 + popped, 100 + popped);
    const PlanResult ref = plan_from_bytes(b.data(), b.size(), layout);
    ASSERT_TRUE(j->result.ok);
    EXPECT_EQ(j->result.plan.id, 100 + popped);
    ASSERT_EQ(j->result.plan.frames.size(), ref.plan.frames.size());
    for (size_t k = 0; k < ref.plan.frames.size(); ++k) {
      EXPECT_EQ(j->result.plan.frames[k].id, ref.plan.frames[k].id);
      EXPECT_EQ(std::memcmp(j->result.plan.frames[k].data, ref.plan.frames[k].data, 8), 0);
    }
    EXPECT_GT(j->validated_ns, 0);
    prep.recycle(j);
    ++popped;
  }
  EXPECT_EQ(prep.in_flight(), 0);
  EXPECT_TRUE(rej.got.empty());
}

TEST(PlanPrep, RejectsAreReportedByTheWorkerAndFreeTheirJob) {
  const Layout layout = Layout::raster(4, 4);
  Rejects rej;
  PlanPrep prep(layout, rej.fn(), 2, 4096);
  prep.start();
  const std::vector<uint8_t> junk(3000, 0x5a);
  const std::string why = plan_from_bytes(junk.data(), junk.size(), layout).reason;
  ASSERT_FALSE(why.empty());
  // Ten rejects through a pool of two: each frees its job, so every push finds one.
  for (int i = 0; i < 10; ++i) {
    ASSERT_TRUE(push_when_free(prep, junk, 0)) << "the pool did not refill after a reject";
  }
  const std::vector<uint8_t> good = plan_bytes(5, 9);
  ASSERT_TRUE(push_when_free(prep, good, 7));
  PrepJob* j = next_ready(prep);
  ASSERT_NE(j, nullptr);
  EXPECT_EQ(j->tag, 7u) << "the rejects never come back as results";
  prep.recycle(j);
  EXPECT_EQ(prep.in_flight(), 0);
  std::lock_guard<std::mutex> lk(rej.mu);
  ASSERT_EQ(rej.got.size(), 10u);
  for (const std::string& s : rej.got) EXPECT_EQ(s, why);
}

TEST(PlanPrep, AFullPoolRefusesAndTakesNothing) {
  const Layout layout = Layout::raster(4, 4);
  Rejects rej;
  PlanPrep prep(layout, rej.fn(), 2, 4096);  // not started: nothing is validated yet
  const std::vector<uint8_t> b = plan_bytes(3, 1);
  EXPECT_TRUE(prep.push(b.data(), b.size(), 1, 0, 0));
  EXPECT_TRUE(prep.push(b.data(), b.size(), 2, 0, 0));
  EXPECT_FALSE(prep.push(b.data(), b.size(), 3, 0, 0));
  EXPECT_EQ(prep.in_flight(), 2);
  EXPECT_EQ(prep.pop_ready(), nullptr);
  prep.start();
  for (uint64_t want : {1u, 2u}) {
    PrepJob* j = next_ready(prep);
    ASSERT_NE(j, nullptr);
    EXPECT_EQ(j->tag, want);
    prep.recycle(j);
  }
  EXPECT_EQ(prep.in_flight(), 0);
}

TEST(PlanPrep, TheReplacedPlanIsFreedByTheWorker) {
  const Layout layout = Layout::raster(4, 4);
  Rejects rej;
  PlanPrep prep(layout, rej.fn(), 1, 4096);
  prep.start();
  const std::vector<uint8_t> b = plan_bytes(3, 1);
  ASSERT_TRUE(prep.push(b.data(), b.size(), 1, 0, 0));
  PrepJob* j = next_ready(prep);
  ASSERT_NE(j, nullptr);
  j->retired.frames.resize(5000);  // what the sending thread moves in: the plan it replaced
  prep.recycle(j);
  ASSERT_TRUE(push_when_free(prep, b, 2));
  PrepJob* again = next_ready(prep);
  ASSERT_EQ(again, j) << "one job: the same one comes round";
  EXPECT_TRUE(again->retired.frames.empty());
  EXPECT_EQ(again->retired.frames.capacity(), 0u) << "freed, not just cleared";
  prep.recycle(again);
}
