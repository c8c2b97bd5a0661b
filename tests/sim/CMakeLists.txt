# Simulator and experiment tests: motor/PID sanity, delay experiments, shape characterization,
# and the SocketCAN (vcan) hardware-in-the-loop attachment in the VM.
add_executable(test_sim_motor test_motor.cpp)
target_link_libraries(test_sim_motor PRIVATE pinarray_sim GTest::gtest_main)
target_compile_options(test_sim_motor PRIVATE ${PINARRAY_WARNINGS})
gtest_discover_tests(test_sim_motor)

add_executable(test_sim_delay test_delay.cpp)
target_link_libraries(test_sim_delay PRIVATE pinarray_experiments GTest::gtest_main)
target_compile_options(test_sim_delay PRIVATE ${PINARRAY_WARNINGS})
gtest_discover_tests(test_sim_delay PROPERTIES LABELS sim)

# About 10-20 s on one core (4,096 modules, 38 buses, 21 s simulated).
add_executable(test_sim_scale test_scale.cpp)
target_link_libraries(test_sim_scale PRIVATE pinarray_experiments GTest::gtest_main)
target_compile_options(test_sim_scale PRIVATE ${PINARRAY_WARNINGS})
gtest_discover_tests(test_sim_scale PROPERTIES LABELS "sim;long" TIMEOUT 300)

if(TARGET pinarray_planners)
  add_executable(test_sim_shapes test_shapes.cpp)
  target_link_libraries(test_sim_shapes PRIVATE pinarray_experiments GTest::gtest_main)
  target_compile_options(test_sim_shapes PRIVATE ${PINARRAY_WARNINGS})
  gtest_discover_tests(test_sim_shapes PROPERTIES LABELS sim)
endif()

add_executable(test_sim_plan_runner test_plan_runner.cpp)
target_link_libraries(test_sim_plan_runner PRIVATE pinarray_sim GTest::gtest_main)
target_compile_options(test_sim_plan_runner PRIVATE ${PINARRAY_WARNINGS})
gtest_discover_tests(test_sim_plan_runner PROPERTIES LABELS sim)

if(TARGET pinarray-viewer)
  add_executable(test_sim_viewer test_viewer.cpp)
  target_link_libraries(test_sim_viewer PRIVATE pinarray_viewer_render GTest::gtest_main)
  target_compile_definitions(test_sim_viewer PRIVATE PINARRAY_VIEWER="$<TARGET_FILE:pinarray-viewer>")
  target_compile_options(test_sim_viewer PRIVATE ${PINARRAY_WARNINGS})
  add_dependencies(test_sim_viewer pinarray-viewer)
  gtest_discover_tests(test_sim_viewer PROPERTIES LABELS sim)
endif()

# Hardware in the loop on vcan0 (the VM; skips here without AF_CAN): raw host, the real daemon.
if(TARGET pinarrayd)
  add_executable(vcan_sim_hil vcan_sim_hil.cpp)
  target_link_libraries(vcan_sim_hil PRIVATE pinarray_sim pinarrayd_process GTest::gtest_main)
  target_compile_definitions(vcan_sim_hil PRIVATE PINARRAYD_BIN="$<TARGET_FILE:pinarrayd>")
  target_link_libraries(vcan_sim_hil PRIVATE pinarray_lcmtypes)
  target_include_directories(vcan_sim_hil PRIVATE ${CMAKE_SOURCE_DIR}/tests/daemon)
  target_compile_options(vcan_sim_hil PRIVATE ${PINARRAY_WARNINGS})
  add_dependencies(vcan_sim_hil pinarrayd)
  gtest_discover_tests(vcan_sim_hil DISCOVERY_TIMEOUT 60 PROPERTIES RESOURCE_LOCK vcan LABELS vcan)
  pinarray_vcan_test(vcan_sim_hil)
endif()

# The daemons backend: 1 ... 38 pinarrayd processes on real LCM, in real time (about 80 s).
# Real time is what it measures (each daemon stands for one Pi and its bus), so it runs alone
# (RUN_SERIAL): 38 SCHED_FIFO daemons keep this 2-core host at load 10-12 by themselves. Its
# bounds (tau within 16 ms of T/4, latch within 5 ms) held with stress-ng --cpu 4 beside it
# (tau 748.9-749.3 ms); FEEDBACK that a starved daemon publishes late is waited for, not lost.
if(TARGET pinarrayd)
  add_executable(test_sim_fleet test_fleet.cpp)
  target_link_libraries(test_sim_fleet PRIVATE pinarray_experiments GTest::gtest_main)
  target_compile_options(test_sim_fleet PRIVATE ${PINARRAY_WARNINGS})
  gtest_discover_tests(test_sim_fleet PROPERTIES LABELS "sim;long;daemons" TIMEOUT 300
                                                 RUN_SERIAL TRUE)
endif()
