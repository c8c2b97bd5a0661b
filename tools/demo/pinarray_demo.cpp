// pinarray-demo: the README's main job — the paper's example terms as frames, and what a
// simulated 4x4 array of module cores displays after each one.
#include <CLI/CLI.hpp>  // CLI::App, CLI11_PARSE

#include <cmath>    // std::lround, std::cos
#include <cstdio>   // std::printf
#include <string>   // std::string
#include <vector>   // std::vector

#include "pinarray/module_core.h"  // pa_core, pa_core_handle, pa_core_target
#include "pinarray/protocol.h"     // pa_msg, pa_encode, pa_kind_name

namespace {

constexpr double kPi = 3.14159265358979323846;

struct Example {
  const char* what;
  pa_msg msg;
};

pa_msg term(uint8_t kind, std::vector<int32_t> fields, bool replace = false) {
  pa_msg m{};
  m.kind = kind;
  m.replace = replace ? 1 : 0;
  for (size_t i = 0; i < fields.size(); ++i) m.f[i] = fields[i];
  return m;
}

// Stroke fraction -> raw amplitude (units of 2^-14 stroke).
int32_t amp(double strokes) { return static_cast<int32_t>(std::lround(strokes * 16384.0)); }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"pinarray demo: broadcast terms -> CAN frames -> what every module shows"};
  int rows = 4, cols = 4;
  app.add_option("--rows", rows, "array rows")->check(CLI::Range(1, 256));
  app.add_option("--cols", cols, "array columns")->check(CLI::Range(1, 256));
  CLI11_PARSE(app, argc, argv);

  const int n = rows * cols;
  std::vector<Example> ex = {
      {"DCT1D a=0.25 t=1 (eq. 1)", term(PA_K_T_DCT1D, {amp(0.25), 1})},
      {"DCT2D a=0.1 u=1 v=1", term(PA_K_T_DCT2D, {amp(0.1), 1, 1})},
      {"Gabor1D a=0.2 p=N/2 k=0 s=N/4 (eq. 3)",
       term(PA_K_T_GABOR1D, {amp(0.2), 32768, 0, 198, 0})},  // M = 454/64 = sqrt(pi) N / s
      {"RBF a=0.3 sigma=1 at (1.5, 1.5) (eq. 4)", term(PA_K_T_RBF, {amp(0.3), 16384, 96, 96})},
      {"wave k_N=pi/2(N-1), vt=0 (eq. 6, replaces)",
       term(PA_K_T_WAVE,
            {static_cast<int32_t>(static_cast<uint32_t>(std::lround(4294967296.0 / (4.0 * (n - 1))))),
             amp(0.0 + std::cos(0.0) * 0.4), 0},
            true)},
  };

  std::vector<pa_core> mods(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    pa_core_init(&mods[i], static_cast<uint32_t>(i + 1), static_cast<uint8_t>(i + 1));
    pa_core_set_geometry(&mods[i], static_cast<uint8_t>(i % cols), static_cast<uint8_t>(i / cols),
                         static_cast<uint16_t>(cols), static_cast<uint16_t>(rows));
  }
  std::printf("pinarray demo: %dx%d simulated modules, display level = half stroke\n", rows, cols);
  for (const Example& e : ex) {
    pa_frame fr{};
    uint8_t clamped = 0;
    const int st = pa_encode(&e.msg, &fr, &clamped);
    std::printf("\n%s\n  frame %03X [%u]", e.what, fr.id, fr.dlc);
    for (int b = 0; b < fr.dlc; ++b) std::printf(" %02X", fr.data[b]);
    std::printf("  (%s, %s)\n", pa_kind_name(e.msg.kind), pa_status_name(st));
    for (pa_core& m : mods) pa_core_handle(&m, &fr);
    std::printf("  displayed height (strokes above the bottom):\n");
    for (int y = 0; y < rows && y < 16; ++y) {
      std::printf("   ");
      for (int x = 0; x < cols && x < 16; ++x)
        std::printf(" %6.3f", pa_core_target(&mods[static_cast<size_t>(y * cols + x)]) / 65536.0);
      std::printf("\n");
    }
  }
  return 0;
}
