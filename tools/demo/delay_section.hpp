// The demo's second part: the paper's two delay experiments on the array simulator.
#pragma once

#include <string>  // std::string

namespace pinarray::demo {

// Runs the binary refresh (Fig. 4(c)) and traveling-wave (Fig. 6(c)) experiments, prints their
// tables, writes <out>/delay.json and <out>/delay.png; true when every measured delay agrees
// with the paper's prediction (broadcast binary: within 1 ms of 0; wave: within one PID period
// of T/4; sequential within 5 % of the prediction). Unless quick, the same on one pinarrayd
// per bus (4,096 modules on 38 daemons: broadcast wave, latched and sequential refresh).
bool run_delay_section(const std::string& out, bool quick);

}  // namespace pinarray::demo
