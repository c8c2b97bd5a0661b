// Physical description of the array and the ball, and the array <-> metre conversions.
#pragma once

namespace pinarray::tracker {

// Array coordinates are in modules: x = column, y = row, module (c, r) sits at (c, r), the same
// coordinates the modules use for T_RBF (DX/DY in 1/64 module). Metres: X = x * pitch, Y = y *
// pitch, Z up from the bottom of the stroke.
struct ArrayGeometry {
  int rows = 16;
  int cols = 16;
  double pitch_m = 0.085 / 4.0;  // the paper's 85 mm 4x4 array: 21.25 mm between modules
  double stroke_m = 0.070;       // the paper's 70 mm stroke
  double cover_m = 0.0200;       // side of a pin's square cover (a 1.25 mm gap between covers)
  double level = 0.5;            // height of a zero accumulator, strokes (pa_core default)

  double width_m() const { return (cols - 1) * pitch_m; }
  double height_m() const { return (rows - 1) * pitch_m; }
  // Array centre in module units.
  double cx() const { return 0.5 * (cols - 1); }
  double cy() const { return 0.5 * (rows - 1); }
};

// The paper's object: an 80 mm, 25 g 3D-printed sphere. A 25 g sphere of that size is mostly
// hollow, so its inertia is close to a thin shell's (I = 2/3 m r^2), which slows its rolling
// response to a slope to 3/5 g sin(theta).
struct BallSpec {
  double radius_m = 0.040;
  double mass_kg = 0.025;
  double inertia_k = 2.0 / 3.0;  // I / (m r^2)
  double rolling_mu = 0.02;      // rolling resistance coefficient (PLA on the covers' caps)
  double viscous_per_s = 0.3;    // velocity damping from air and the bumps between covers, 1/s
};

}  // namespace pinarray::tracker
