# Tracker tests: detection on rendered frames, calibration, estimation, controller, the closed
# loop in simulation. Until the top-level part list names tracker/, this folder adds it.
if(NOT TARGET pinarray_tracker)
  add_subdirectory(${PROJECT_SOURCE_DIR}/tracker ${CMAKE_BINARY_DIR}/tracker)
endif()

add_executable(test_tracker test_detector.cpp test_components.cpp test_closed_loop.cpp)
target_link_libraries(test_tracker PRIVATE pinarray_tracker GTest::gtest_main)
target_compile_options(test_tracker PRIVATE ${PINARRAY_WARNINGS})
target_compile_definitions(test_tracker PRIVATE
  TRACKER_TEST_OUT="${CMAKE_CURRENT_BINARY_DIR}")
gtest_discover_tests(test_tracker DISCOVERY_TIMEOUT 60 PROPERTIES LABELS tracker)
