// Codec over the real socket: the daemon on vcan0 sends its startup geometry and a set of golden
// plans; a raw-socket capture (and candump -L, where installed) decodes to the expected frames.
#include <cmath>   // std::fabs
#include <cstdio>  // popen

#include "vcan_rig.hpp"  // vcan::Capture, vcan::Daemon

using testing_pa::frame;
using testing_pa::item;
using testing_pa::plan;

namespace {

struct Golden {
  pinarray::plan_t plan;
  std::vector<pa_frame> frames;  // what must appear on the wire, in order
};

std::vector<Golden> golden() {
  std::vector<Golden> g;
  auto add = [&](pinarray::plan_t p, std::vector<pa_frame> f) {
    g.push_back({std::move(p), std::move(f)});
  };
  int64_t id = 10;
  add(plan({item(PA_K_T_DCT1D, 0, {-1200, 3})}, 0, false, id++),
      {frame(PA_K_T_DCT1D, 0, {-1200, 3})});
  add(plan({item(PA_K_T_DCT2D, 0, {900, 1, 2}, true)}, 0, true, id++),
      {frame(PA_K_CTL_CLEAR, 0, {0}), frame(PA_K_T_DCT2D, 0, {900, 1, 2}, true)});
  add(plan({item(PA_K_T_GABOR1D, 0, {3000, 40000, 1024, 0x2A5, 17})}, 0, false, id++),
      {frame(PA_K_T_GABOR1D, 0, {3000, 40000, 1024, 0x2A5, 17})});
  add(plan({item(PA_K_T_GABOR2D, 0, {-700, 77, -5, 300, 12, 100, 90})}, 0, false, id++),
      {frame(PA_K_T_GABOR2D, 0, {-700, 77, -5, 300, 12, 100, 90})});
  add(plan({item(PA_K_T_RBF, 0, {32767, 65535, -32768, 32767}, true),
            item(PA_K_T_RBF, 0, {-5, 0, 0, 0})},
           pinarray::plan_t::DISPLAY_LATCHED, false, id++),
      {frame(PA_K_CTL_CLEAR, 0, {1}), frame(PA_K_T_RBF, 0, {32767, 65535, -32768, 32767}, true),
       frame(PA_K_T_RBF, 0, {-5, 0, 0, 0}), frame(PA_K_CTL_LATCH, 0, {})});
  add(plan({item(PA_K_T_WAVE, 0, {static_cast<int32_t>(0x9E3779B9u), 1000, -1000})}, 0, false,
           id++),
      {frame(PA_K_T_WAVE, 0, {static_cast<int32_t>(0x9E3779B9u), 1000, -1000})});
  std::vector<pinarray::plan_item_t> seq;
  std::vector<pa_frame> seqf;
  for (int n = 1; n <= 16; ++n) {
    seq.push_back(item(PA_K_SETPOINT, static_cast<int16_t>(n), {n * 8000 - 131072}));
    seqf.push_back(frame(PA_K_SETPOINT, static_cast<uint8_t>(n), {n * 8000 - 131072}));
  }
  add(plan(seq, pinarray::plan_t::DISPLAY_RAW, false, id++), seqf);
  add(plan({item(PA_K_CTL_FEEDBACK, 3, {25}), item(PA_K_CFG_LIMITS, 4, {100, 60000, 500}),
            item(PA_K_CFG_PID, 0, {256, 1, 2}), item(PA_K_CTL_HEARTBEAT, 0, {65535})},
           pinarray::plan_t::DISPLAY_RAW, false, id++),
      {frame(PA_K_CTL_FEEDBACK, 3, {25}), frame(PA_K_CFG_LIMITS, 4, {100, 60000, 500}),
       frame(PA_K_CFG_PID, 0, {256, 1, 2}), frame(PA_K_CTL_HEARTBEAT, 0, {65535})});
  return g;
}

std::vector<pa_frame> expected_geometry() {
  std::vector<pa_frame> v;
  for (int y = 0; y < 4; ++y) {
    for (int x = 0; x < 4; ++x) {
      v.push_back(
          frame(PA_K_CFG_GEOMETRY, static_cast<uint8_t>(1 + y * 4 + x), {x, y, 3, 3, 32768}));
    }
  }
  return v;
}

void expect_same(const std::vector<pa_frame>& got, const std::vector<pa_frame>& want,
                 const char* what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (size_t i = 0; i < want.size(); ++i) {
    EXPECT_TRUE(testing_pa::same(got[i], want[i]))
        << what << " frame " << i << " id 0x" << std::hex << got[i].id;
    pa_msg m{};
    EXPECT_EQ(pa_decode(&got[i], &m), PA_OK) << what << " frame " << i;
  }
}

// "(1700000000.123456) vcan0 105#0011223344556677" -> frame
bool parse_candump(const std::string& line, pa_frame* f) {
  const size_t hash = line.find('#');
  if (hash == std::string::npos || hash < 3) return false;
  const size_t sp = line.rfind(' ', hash);
  *f = pa_frame{};
  f->id = static_cast<uint16_t>(std::stoul(line.substr(sp + 1, hash - sp - 1), nullptr, 16));
  std::string hex = line.substr(hash + 1);
  while (!hex.empty() && (hex.back() == '\n' || hex.back() == '\r')) hex.pop_back();
  f->dlc = static_cast<uint8_t>(hex.size() / 2);
  for (size_t i = 0; i < f->dlc && i < 8; ++i)
    f->data[i] = static_cast<uint8_t>(std::stoul(hex.substr(2 * i, 2), nullptr, 16));
  return true;
}

}  // namespace

TEST(VcanCodec, GoldenPlansOverTheRealSocket) {
  const std::string why = vcan::unavailable();
  if (!why.empty()) GTEST_SKIP() << why;
  const bool have_candump = vcan::sh("command -v candump >/dev/null 2>&1") == 0;
  const std::string dump =
      testing::TempDir() + "pinarrayd_candump_" + std::to_string(getpid()) + ".log";
  // -n: candump exits by itself after exactly the frames expected (16 geometry + the golden
  // plans), flushing its output; one frame missing and it is still running at the end.
  size_t total = 16;
  for (const Golden& g : golden()) total += g.frames.size();
  if (have_candump) {
    vcan::sh("candump -L -n " + std::to_string(total) + " vcan0 > " + dump +
             " 2>/dev/null & echo $! > " + dump + ".pid");
  }
  vcan::Capture cap;
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  vcan::Daemon d({"--t-msg", "0.001"});
  ASSERT_TRUE(d.wait_status(10)) << "no status from the daemon";
  // Startup: every module its CFG_GEOMETRY (raster 4x4, level half stroke).
  ASSERT_TRUE(cap.wait(
      [](const std::vector<vcan::Cap>& v) { return vcan::only(v, PA_FC_CONFIG).size() >= 16; }, 5));
  expect_same(vcan::only(cap.frames(), PA_FC_CONFIG), expected_geometry(), "geometry");
  std::vector<pa_frame> want;
  for (const Golden& g : golden()) {
    cap.clear();
    d.publish(g.plan);
    const size_t n = g.frames.size();
    ASSERT_TRUE(cap.wait([n](const std::vector<vcan::Cap>& v) { return v.size() >= n; }, 5))
        << "plan " << g.plan.plan_id;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // nothing extra may follow
    std::vector<pa_frame> got;
    for (const vcan::Cap& c : cap.frames()) got.push_back(c.f);
    expect_same(got, g.frames, ("plan " + std::to_string(g.plan.plan_id)).c_str());
    want.insert(want.end(), g.frames.begin(), g.frames.end());
  }
  // A plan that cannot be encoded exactly puts nothing on the wire.
  cap.clear();
  d.publish(plan({item(PA_K_T_RBF, 0, {0, 70000, 0, 0})}, 0, false, 99));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_TRUE(cap.frames().empty());
  EXPECT_GE(d.status().plans_rejected, 1);
  EXPECT_EQ(d.stop(), 0);
  if (have_candump) {
    bool exited = false;
    for (int i = 0; i < 100 && !exited; ++i) {
      exited = vcan::sh("kill -0 $(cat " + dump + ".pid) 2>/dev/null") != 0;
      if (!exited) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    if (!exited) vcan::sh("kill $(cat " + dump + ".pid) 2>/dev/null");
    EXPECT_TRUE(exited) << "candump did not see all " << total << " frames";
    FILE* f = std::fopen(dump.c_str(), "r");
    ASSERT_NE(f, nullptr);
    std::vector<pa_frame> got;
    char line[256];
    int skip = 16;  // the startup geometry, checked above
    while (std::fgets(line, sizeof(line), f)) {
      pa_frame fr{};
      if (parse_candump(line, &fr) && skip-- <= 0) got.push_back(fr);
    }
    std::fclose(f);
    expect_same(got, want, "candump -L");
  }
}
