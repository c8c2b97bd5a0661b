# Daemon tests: unit tests, the sanitizer fuzz run, systemd checks, the end-to-end sim run with
# the Python client, and the AF_CAN tests the vcan VM runs (pinarray_vcan_test).
set(DAEMON_UNIT_TESTS test_can_timing test_sim_bus test_validate test_scheduler test_config)
foreach(t ${DAEMON_UNIT_TESTS})
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE pinarrayd_lib GTest::gtest_main)
  target_compile_options(${t} PRIVATE ${PINARRAY_WARNINGS})
  gtest_discover_tests(${t} TEST_PREFIX "daemon." DISCOVERY_TIMEOUT 30)
endforeach()
target_compile_definitions(test_config PRIVATE PINARRAYD_DEFAULT_TOML="${PINARRAYD_SOURCE_DIR}/pinarrayd.toml")
