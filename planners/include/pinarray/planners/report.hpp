// Reports of plans: JSON (errors, errors_quantized, terms) and a table for people.
#pragma once

#include <string>  // std::string
#include <vector>  // std::vector

#include <nlohmann/json.hpp>  // nlohmann::json

#include "pinarray/planners/planner.hpp"  // Plan
#include "pinarray/planners/shape.hpp"    // Shape

namespace pinarray::planners {

// Field names of a kind in protocol.h order ("A", "T", ...).
const std::vector<const char*>& field_names(uint8_t kind);
nlohmann::json msg_json(const pa_msg& m);
nlohmann::json plan_json(const Plan& p);
// {"shape": {...}, "methods": {"mp": plan_json, ...}}
nlohmann::json report_json(const Shape& s, const std::string& normalization,
                           const std::vector<Plan>& plans);
// Messages to 20 % and 5 % error, float and displayed, and the final errors.
std::string report_table(const Shape& s, const std::vector<Plan>& plans);

}  // namespace pinarray::planners
