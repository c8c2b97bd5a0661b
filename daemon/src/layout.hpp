// The array layout: which node sits at which (x, y), and the array size the plans must match.
#pragma once

#include <cstdint>  // uint8_t
#include <string>   // std::string
#include <vector>   // std::vector

namespace pinarrayd {

struct ModulePlace {
  uint8_t node;  // 1..127
  uint8_t x, y;  // column, row
};

struct Layout {
  int rows = 4, cols = 4;
  std::vector<ModulePlace> modules;

  // Node 1 + y * cols + x at (x, y): the default when the config gives no map.
  static Layout raster(int rows, int cols);
  // Part of a bigger array on one bus: modules first_module .. first_module + count - 1 of the
  // rows x cols array in raster order (module 1 + y * cols + x), nodes 1 .. count.
  static Layout window(int rows, int cols, int first_module, int count);
  bool has_node(int node) const;
  // Empty when consistent; else why not (sizes, duplicate nodes or places, out of the array).
  std::string check() const;
};

}  // namespace pinarrayd
