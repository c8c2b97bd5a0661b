// JSON and table reports of plans.
#include "pinarray/planners/report.hpp"

#include <cstdio>   // std::snprintf
#include <map>      // std::map
#include <sstream>  // std::ostringstream

namespace pinarray::planners {

const std::vector<const char*>& field_names(uint8_t kind) {
  static const std::map<int, std::vector<const char*>> names = [] {
    std::map<int, std::vector<const char*>> m;
#define PA_X_FIELD_NAME(k, name, start, width, sgn, lo, hi, scale, unit, doc) \
  m[PA_K_##k].push_back(#name);
    PA_FIELDS(PA_X_FIELD_NAME)
#undef PA_X_FIELD_NAME
    return m;
  }();
  static const std::vector<const char*> none;
  auto it = names.find(kind);
  return it == names.end() ? none : it->second;
}

nlohmann::json msg_json(const pa_msg& m) {
  nlohmann::json j;
  j["kind"] = pa_kind_name(m.kind);
  j["node"] = m.node;
  j["replace"] = m.replace != 0;
  nlohmann::json f = nlohmann::json::object();
  const auto& names = field_names(m.kind);
  for (size_t i = 0; i < names.size(); ++i) {
    // 32-bit unsigned fields are held as their bit pattern in int32.
    if (m.kind == PA_K_T_WAVE && i == PA_T_WAVE_K)
      f[names[i]] = static_cast<uint32_t>(m.f[i]);
    else
      f[names[i]] = m.f[i];
  }
  j["fields"] = f;
  return j;
}

static nlohmann::json num(double v) {
  if (std::isinf(v)) return "inf";
  return v;
}

nlohmann::json plan_json(const Plan& p) {
  nlohmann::json j;
  j["method"] = method_name(p.method);
  j["rows"] = p.rows;
  j["cols"] = p.cols;
  j["messages"] = p.items.size();
  j["errors"] = p.errors;
  j["errors_quantized"] = p.errors_quantized;
  for (double t : {0.2, 0.05}) {
    char key[16];
    std::snprintf(key, sizeof key, "%g", t);
    j["messages_to"][key] = messages_to(p.errors, t);
    j["messages_to_quantized"][key] = messages_to(p.errors_quantized, t);
  }
  nlohmann::json terms = nlohmann::json::array();
  for (size_t k = 0; k < p.items.size(); ++k) {
    nlohmann::json t = msg_json(p.items[k]);
    if (k < p.item_module.size()) t["module"] = p.item_module[k];
    terms.push_back(t);
  }
  j["terms"] = terms;
  nlohmann::json ft = nlohmann::json::array();
  for (const auto& t : p.float_terms) {
    nlohmann::json o;
    o["kind"] = pa_kind_name(t.kind);
    const auto& names = float_term_names(t.kind);
    for (size_t i = 0; i < names.size() && i < t.v.size(); ++i) o[names[i]] = num(t.v[i]);
    ft.push_back(o);
  }
  j["float_terms"] = ft;
  j["displayed_hu"] = p.displayed_hu;
  if (!p.unsendable.empty()) j["unsendable"] = p.unsendable;
  return j;
}

nlohmann::json report_json(const Shape& s, const std::string& normalization,
                           const std::vector<Plan>& plans) {
  nlohmann::json j;
  j["shape"]["name"] = s.name;
  j["shape"]["rows"] = s.rows;
  j["shape"]["cols"] = s.cols;
  j["shape"]["normalization"] = normalization;
  j["shape"]["target"] = std::vector<double>(s.f.data(), s.f.data() + s.f.size());
  j["methods"] = nlohmann::json::object();
  for (const auto& p : plans) j["methods"][method_name(p.method)] = plan_json(p);
  return j;
}

std::string report_table(const Shape& s, const std::vector<Plan>& plans) {
  std::ostringstream o;
  char line[256];
  std::snprintf(line, sizeof line,
                "shape %s %dx%d: messages to reach the error (float / displayed)\n", s.name.c_str(),
                s.rows, s.cols);
  o << line;
  std::snprintf(line, sizeof line, "%-11s %8s %13s %13s %12s %12s\n", "method", "messages",
                "to 20%", "to 5%", "final float", "final shown");
  o << line;
  auto cnt = [](int k) { return k < 0 ? std::string("-") : std::to_string(k); };
  for (const auto& p : plans) {
    const std::string a =
        cnt(messages_to(p.errors, 0.2)) + " / " + cnt(messages_to(p.errors_quantized, 0.2));
    const std::string b =
        cnt(messages_to(p.errors, 0.05)) + " / " + cnt(messages_to(p.errors_quantized, 0.05));
    std::snprintf(line, sizeof line, "%-11s %8zu %13s %13s %12.3e %12.3e\n", method_name(p.method),
                  p.items.size(), a.c_str(), b.c_str(), p.errors.back(), p.errors_quantized.back());
    o << line;
  }
  return o.str();
}

}  // namespace pinarray::planners
