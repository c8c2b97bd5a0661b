// Validation of every LCM message the daemon receives, and the exact plan -> frames mapping.
#pragma once

#include <cstddef>  // size_t
#include <cstdint>  // int64_t
#include <string>   // std::string
#include <vector>   // std::vector

#include "layout.hpp"     // Layout
#include "scheduler.hpp"  // Plan, pa_frame

namespace pinarray {
class plan_t;
class command_t;
}  // namespace pinarray

namespace pinarrayd {

constexpr size_t kMaxPlanItems = 4096;  // ~20 s of frames at 5 ms: anything longer is absurd
constexpr size_t kMaxSourceLen = 256;   // plan_t.source
constexpr double kMinTmsg = 0.0002, kMaxTmsg = 0.1;  // s

struct PlanResult {
  bool ok = false;
  std::string reason;       // why rejected
  Plan plan;                // the frames to send, when ok
  int64_t start_utime = 0;  // plan_t.start_utime: the caller maps it to plan.start_ns
  // Streaming (plan_t.first_item, more): a part's place in its plan and what it must share
  // with the plan's first part. plan.slots count from 0 within the part; slots is how many
  // time slots the part takes (its frames and the items skipped for other buses).
  int32_t first_item = 0;
  bool more = false;
  int32_t items = 0;  // plan_t.num_items
  int32_t slots = 0;
  int8_t display = 0;
  int16_t rows = 0, cols = 0;
  int8_t addressing = 0;
  double t_msg_s = 0;
};

enum class CommandAction { Frame, Estop, Cancel };

struct CommandResult {
  bool ok = false;
  std::string reason;
  CommandAction action = CommandAction::Frame;
  pa_frame frame{};
};

// Structural check of raw plan_t / command_t bytes before the generated decoder sees them:
// it trusts string and array lengths (a negative or huge num_items makes it allocate without
// bound), so they are checked against the bytes actually present. Empty string: fine.
std::string check_plan_wire(const void* buf, size_t n);
// The longest plan_t message check_plan_wire accepts (kMaxPlanItems items, a 256-byte source).
size_t max_plan_wire_bytes();
std::string check_command_wire(const void* buf, size_t n);

// Encode m exactly: PA_OK from pa_encode (nothing clamped) and a decode that gives m back.
bool encode_exact(const pa_msg& m, pa_frame* f, std::string* reason);
// Range check of one raw field against the header's table (32-bit unsigned: any bit pattern).
bool field_in_range(uint8_t kind, int index, int64_t value);

PlanResult validate_plan(const pinarray::plan_t& p, const Layout& layout);
CommandResult validate_command(const pinarray::command_t& c, const Layout& layout);
// Bytes -> pre-check -> decode -> validation: the path the fuzz test drives.
PlanResult plan_from_bytes(const void* buf, size_t n, const Layout& layout);
CommandResult command_from_bytes(const void* buf, size_t n, const Layout& layout);

// CFG_GEOMETRY for every module of the layout, with the zero-accumulator level in hu.
std::vector<pa_frame> geometry_frames(const Layout& layout, uint16_t level_hu);

}  // namespace pinarrayd
