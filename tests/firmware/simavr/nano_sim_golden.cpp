// simavr: every golden term vector (tests/golden/vectors.json) through the real Nano .elf.
// For each evaluation point: CFG_GEOMETRY (node 1 at x, y of cols x rows), CLEAR, the term
// frame, all over the simulated MCP2515; then the firmware's accumulator must equal the
// vector's hu exactly (the same check test_nano_logic makes on the host build).
#include <cstdio>               // std::printf
#include <cstring>              // std::memset
#include <fstream>              // std::ifstream
#include <nlohmann/json.hpp>    // nlohmann::json: the golden vectors
#include "config.h"             // pa_nano_cfg, pa_cfg_pack
#include "harness.h"            // harness, h_*
#include "pinarray/protocol.h"  // pa_msg, pa_encode, PA_LAYOUT_HASH

namespace {

harness H;  // large: static

pa_frame encode(const pa_msg& m) {
  pa_frame f;
  pa_encode(&m, &f, nullptr);
  return f;
}

pa_msg msg(uint8_t kind, uint8_t node) {
  pa_msg m;
  std::memset(&m, 0, sizeof m);
  m.kind = kind;
  m.node = node;
  return m;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s <firmware.elf> <vectors.json>\n", argv[0]);
    return 2;
  }
  std::ifstream in(argv[2]);
  if (!in) {
    std::printf("FAIL: cannot open %s\n", argv[2]);
    return 1;
  }
  nlohmann::json j = nlohmann::json::parse(in);
  if (j.at("layout_hash").get<uint32_t>() != PA_LAYOUT_HASH) {
    std::printf("FAIL: vectors for layout %u, firmware built for %u\n",
                j.at("layout_hash").get<uint32_t>(), (unsigned)PA_LAYOUT_HASH);
    return 1;
  }
  uint8_t img[PA_CFG_SIZE];
  pa_nano_cfg c;
  pa_cfg_defaults(&c, 0xA5A5F00Du);
  c.node = 1;
  c.level = 0;
  pa_cfg_pack(&c, img);
  if (h_init(&H, argv[1], img, PA_CFG_SIZE) != 0) return 1;
  h_run_ms(&H, 30);
  int checked = 0, failed = 0, frames = 0;
  for (const auto& v : j.at("frames")) {
    if (!v.contains("eval")) continue;
    pa_frame fr{};
    fr.id = v.at("id").get<uint16_t>();
    fr.dlc = v.at("dlc").get<uint8_t>();
    for (int i = 0; i < 8; ++i) fr.data[i] = v.at("data")[i].get<uint8_t>();
    ++frames;
    for (const auto& e : v.at("eval")) {
      pa_msg g = msg(PA_K_CFG_GEOMETRY, 1);
      g.f[PA_CFG_GEOMETRY_COL] = e.at("x").get<int>();
      g.f[PA_CFG_GEOMETRY_ROW] = e.at("y").get<int>();
      g.f[PA_CFG_GEOMETRY_COLS_M1] = e.at("cols").get<int>() - 1;
      g.f[PA_CFG_GEOMETRY_ROWS_M1] = e.at("rows").get<int>() - 1;
      pa_msg clr = msg(PA_K_CTL_CLEAR, 1);
      pa_frame gf = encode(g), cf = encode(clr);
      int ok = h_send(&H, &gf, 5) == 0 && h_send(&H, &cf, 5) == 0 && h_send(&H, &fr, 5) == 0;
      int32_t want = e.at("hu").get<int32_t>(), got = h_acc(&H);
      if (!ok || got != want) {
        if (++failed <= 10)
          std::printf("FAIL %s at %s: firmware %ld, vector %ld%s\n",
                      v.at("name").get<std::string>().c_str(), e.dump().c_str(), (long)got,
                      (long)want, ok ? "" : " (a frame was not handled)");
      }
      ++checked;
    }
  }
  if (checked < 100) {
    std::printf("FAIL: only %d evaluation points in %s\n", checked, argv[2]);
    ++failed;
  }
  std::printf(
      "golden: %d term frames at %d points through the AVR firmware, %u rejects, "
      "%d mismatches\n",
      frames, checked, h_rejects(&H), failed);
  if (h_rejects(&H) != 0) ++failed;
  std::printf("golden: %s\n", failed ? "FAILED" : "passed");
  return failed ? 1 : 0;
}
