// Cross-language LCM: a Python plan_t over real UDP multicast, received and encoded here in C++.
//
// The test subscribes, then starts tests/python/lcm_publish_plan.py, which publishes a plan_t with
// items of every frame kind plus, on a second channel, the frames pinarray_proto (Python, from
// layout.json) makes of them. Each received item must encode with pa_encode to those bytes.
#include <signal.h>    // kill, SIGKILL
#include <spawn.h>     // posix_spawn
#include <sys/wait.h>  // waitpid, WIFEXITED
#include <unistd.h>    // getpid

#include <chrono>  // std::chrono::steady_clock
#include <set>     // std::set
#include <string>  // std::string
#include <vector>  // std::vector

#include <gtest/gtest.h>      // TEST, ASSERT_EQ
#include <lcm/lcm-cpp.hpp>    // lcm::LCM, lcm::ReceiveBuffer
#include <nlohmann/json.hpp>  // nlohmann::json

#include "layout_table.hpp"     // pinarray::layout::kinds
#include "pinarray/plan_t.hpp"  // pinarray::plan_t (lcm-gen)
#include "pinarray/protocol.h"  // pa_encode, pa_decode, pa_kind_name

extern char** environ;  // posix_spawn: the child gets ctest's PYTHONPATH

namespace {

// Test-specific port: parallel tests on the default LCM port cannot disturb this one.
const char* const kUrl = "udpm://239.255.76.67:7731?ttl=0";

struct Receiver {
  bool have_plan = false, have_expect = false;
  pinarray::plan_t plan;
  nlohmann::json expect;
  std::string error;

  void on_plan(const lcm::ReceiveBuffer*, const std::string&, const pinarray::plan_t* m) {
    if (!have_plan) plan = *m;
    have_plan = true;
  }
  void on_expect(const lcm::ReceiveBuffer* rb, const std::string&) {
    if (have_expect) return;
    const char* p = static_cast<const char*>(rb->data);
    expect = nlohmann::json::parse(p, p + rb->data_size, nullptr, false);
    if (expect.is_discarded()) error = "expectation is not JSON";
    have_expect = true;
  }
};

pid_t spawn_publisher(const std::string& channel, const std::string& expect_channel) {
  std::vector<std::string> args = {
      PINARRAY_PYTHON, PINARRAY_PUBLISHER, "--url",       kUrl, "--channel",
      channel,         "--expect",         expect_channel};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = -1;
  if (posix_spawn(&pid, argv[0], nullptr, nullptr, argv.data(), environ) != 0) return -1;
  return pid;
}

TEST(LcmPlan, PythonPlanDecodesAndEncodesLikePinarrayProto) {
  lcm::LCM lc(kUrl);
  ASSERT_TRUE(lc.good()) << "LCM could not open " << kUrl;
  const std::string tag = std::to_string(getpid());
  const std::string channel = "PINARRAY_TEST_PLAN_" + tag,
                    expect_channel = "PINARRAY_TEST_EXPECT_" + tag;
  Receiver rx;
  lc.subscribe(channel, &Receiver::on_plan, &rx);
  lc.subscribe(expect_channel, &Receiver::on_expect, &rx);

  pid_t child = spawn_publisher(channel, expect_channel);
  ASSERT_GT(child, 0) << "cannot start " << PINARRAY_PYTHON;
  int status = 0;
  bool exited = false;
  auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < deadline &&
         !(exited && rx.have_plan && rx.have_expect)) {
    lc.handleTimeout(50);
    if (!exited && waitpid(child, &status, WNOHANG) == child) exited = true;
    // The publisher is done: anything it sent has arrived by now, give it a moment more.
    if (exited && !(rx.have_plan && rx.have_expect)) {
      for (int i = 0; i < 10 && !(rx.have_plan && rx.have_expect); ++i) lc.handleTimeout(50);
      break;
    }
  }
  if (!exited) {
    kill(child, SIGKILL);
    waitpid(child, &status, 0);
    FAIL() << "publisher did not finish in 20 s";
  }
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "publisher failed: " << status;
  ASSERT_TRUE(rx.have_plan) << "no plan_t arrived over " << kUrl;
  ASSERT_TRUE(rx.have_expect) << "no expectation arrived over " << kUrl;
  ASSERT_TRUE(rx.error.empty()) << rx.error;

  const pinarray::plan_t& plan = rx.plan;
  const nlohmann::json& want = rx.expect.at("items");
  EXPECT_EQ(plan.version, pinarray::plan_t::VERSION);
  EXPECT_EQ(plan.plan_id, rx.expect.at("plan_id").get<int64_t>());
  EXPECT_EQ(plan.source, rx.expect.at("source").get<std::string>());
  EXPECT_EQ(plan.display, pinarray::plan_t::DISPLAY_LATCHED);
  EXPECT_TRUE(plan.clear_first);
  EXPECT_EQ(plan.rows, 16);
  EXPECT_EQ(plan.cols, 16);
  EXPECT_EQ(plan.t_msg_s, 0.001);
  EXPECT_EQ(plan.start_utime, rx.expect.at("start_utime").get<int64_t>());
  EXPECT_EQ(plan.addressing, pinarray::plan_t::ADDRESS_MODULE);
  EXPECT_EQ(plan.first_item, 0);
  EXPECT_FALSE(plan.more);
  ASSERT_EQ(plan.num_items, (int32_t)plan.items.size());
  ASSERT_EQ(plan.items.size(), want.size());

  std::set<int> kinds_seen;
  for (size_t i = 0; i < plan.items.size(); ++i) {
    const pinarray::plan_item_t& it = plan.items[i];
    const nlohmann::json& w = want[i];
    SCOPED_TRACE("item " + std::to_string(i) + " " + w.at("kind").get<std::string>());
    EXPECT_STREQ(pa_kind_name((uint8_t)it.kind), w.at("kind").get<std::string>().c_str());
    EXPECT_EQ(it.node, w.at("node").get<int>());
    EXPECT_EQ(it.replace, w.at("replace").get<bool>());
    for (int f = 0; f < PA_MAX_FIELDS; ++f) EXPECT_EQ(it.field[f], w.at("field")[f].get<int32_t>());
    kinds_seen.insert(it.kind);

    pa_msg m{};
    m.kind = (uint8_t)it.kind;
    m.node = (uint8_t)it.node;
    m.replace = it.replace ? 1 : 0;
    for (int f = 0; f < PA_MAX_FIELDS; ++f) m.f[f] = it.field[f];
    pa_frame fr;
    uint8_t clamped = 0xFF;
    ASSERT_EQ(pa_encode(&m, &fr, &clamped), PA_OK);
    EXPECT_EQ(clamped, 0);
    EXPECT_EQ(fr.id, w.at("id").get<uint16_t>());
    EXPECT_EQ(fr.dlc, w.at("dlc").get<uint8_t>());
    for (int b = 0; b < 8; ++b)
      EXPECT_EQ(fr.data[b], w.at("data")[b].get<uint8_t>()) << "byte " << b;

    pa_msg back;
    ASSERT_EQ(pa_decode(&fr, &back), PA_OK);
    EXPECT_EQ(back.kind, m.kind);
    for (int f = 0; f < PA_MAX_FIELDS; ++f) EXPECT_EQ(back.f[f], m.f[f]);
  }
  EXPECT_EQ(kinds_seen.size(), pinarray::layout::kinds().size());  // every kind crossed over
}

}  // namespace
