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

# Through the real daemon, when this build has it (the simulated bus of pinarrayd).
if(TARGET pinarrayd)
  add_test(NAME tracker_daemon_loop
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/daemon_loop.sh $<TARGET_FILE:pinarrayd>
                   $<TARGET_FILE:pinarray-tracker>)
  set_tests_properties(tracker_daemon_loop PROPERTIES LABELS tracker TIMEOUT 60)
endif()
# The CLI's lock-step simulation writes its plot.
add_test(NAME tracker_cli_sim
         COMMAND pinarray-tracker sim --path circle:3 --png ${CMAKE_CURRENT_BINARY_DIR}/cli_circle.png)
set_tests_properties(tracker_cli_sim PROPERTIES LABELS tracker TIMEOUT 120)
