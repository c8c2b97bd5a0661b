# Python-side protocol tests (pytest via ctest) and the cross-language LCM test.
# tests/golden is not in tests/CMakeLists.txt's list, so it is added from here (once).
if(NOT TARGET test_golden)
  add_subdirectory(${CMAKE_CURRENT_SOURCE_DIR}/../golden ${CMAKE_CURRENT_BINARY_DIR}/../golden)
endif()
