// Layout construction and consistency checks.
#include "layout.hpp"

#include <set>      // std::set
#include <utility>  // std::pair

namespace pinarrayd {

Layout Layout::raster(int rows, int cols) {
  Layout l;
  l.rows = rows;
  l.cols = cols;
  if (rows < 1 || cols < 1 || rows * cols > 127) return l;  // check() reports it
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      l.modules.push_back(ModulePlace{static_cast<uint8_t>(1 + y * cols + x),
                                      static_cast<uint8_t>(x), static_cast<uint8_t>(y)});
    }
  }
  return l;
}

Layout Layout::window(int rows, int cols, int first_module, int count) {
  Layout l;
  l.rows = rows;
  l.cols = cols;
  if (rows < 1 || cols < 1 || count < 1 || count > 127 || first_module < 1 ||
      first_module - 1 + count > rows * cols) {
    return l;  // no modules: check() reports it, finish_config says why
  }
  for (int i = 0; i < count; ++i) {
    const int m = first_module - 1 + i;
    l.modules.push_back(ModulePlace{static_cast<uint8_t>(1 + i), static_cast<uint8_t>(m % cols),
                                    static_cast<uint8_t>(m / cols)});
  }
  return l;
}

bool Layout::has_node(int node) const {
  for (const ModulePlace& m : modules) {
    if (m.node == node) return true;
  }
  return false;
}

std::string Layout::check() const {
  if (rows < 1 || cols < 1 || rows > 256 || cols > 256) {
    return "rows and cols must be 1..256 (got " + std::to_string(rows) + "x" +
           std::to_string(cols) + ")";
  }
  if (modules.empty()) {
    return "no modules: " + std::to_string(rows) + "x" + std::to_string(cols) +
           " needs more than the 127 node ids of one bus, give a module map";
  }
  if (modules.size() > 127) return "more than 127 modules on one bus";
  std::set<int> nodes;
  std::set<std::pair<int, int>> places;
  for (const ModulePlace& m : modules) {
    if (m.node < 1 || m.node > 127) return "node " + std::to_string(m.node) + " not in 1..127";
    if (m.x >= cols || m.y >= rows) {
      return "node " + std::to_string(m.node) + " at (" + std::to_string(m.x) + ", " +
             std::to_string(m.y) + ") is outside the " + std::to_string(rows) + "x" +
             std::to_string(cols) + " array";
    }
    if (!nodes.insert(m.node).second) return "node " + std::to_string(m.node) + " twice";
    if (!places.insert({m.x, m.y}).second) {
      return "two modules at (" + std::to_string(m.x) + ", " + std::to_string(m.y) + ")";
    }
  }
  return "";
}

}  // namespace pinarrayd
