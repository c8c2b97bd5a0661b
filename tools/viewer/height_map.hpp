// Renders an array_state_t as three height maps (target, predicted, simulated) side by side.
#pragma once

#include <opencv2/core.hpp>  // cv::Mat

#include "pinarray/array_state_t.hpp"  // pinarray::array_state_t

namespace pinarray::viewer {

// cell: pixels per module (at least 4); heights are strokes (0 = bottom, 1 = top) coloured with
// VIRIDIS; a frame with rows * cols != n or mismatched vectors renders as a red "bad frame".
cv::Mat render(const pinarray::array_state_t& s, int cell = 40);

}  // namespace pinarray::viewer
