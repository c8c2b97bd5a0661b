# Daemon tests: unit tests, the sanitizer fuzz run, systemd checks, the end-to-end sim run with
# the Python client, and the AF_CAN tests the vcan VM runs (pinarray_vcan_test).
# The manual clock the scheduler, stream and daemon logic tests run on (no wall-clock bounds).
add_library(pinarray_manual_clock STATIC manual_clock.cpp)
target_link_libraries(pinarray_manual_clock PUBLIC pinarrayd_lib GTest::gtest)
target_include_directories(pinarray_manual_clock PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(pinarray_manual_clock PRIVATE ${PINARRAY_WARNINGS})

set(DAEMON_UNIT_TESTS test_can_timing test_sim_bus test_validate test_scheduler test_config test_daemon
    test_plan_prep
    test_stream)
foreach(t ${DAEMON_UNIT_TESTS})
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE pinarrayd_lib pinarray_manual_clock GTest::gtest_main)
  target_compile_options(${t} PRIVATE ${PINARRAY_WARNINGS})
  gtest_discover_tests(${t} TEST_PREFIX "daemon." DISCOVERY_TIMEOUT 30)
endforeach()
target_compile_definitions(test_config PRIVATE PINARRAYD_DEFAULT_TOML="${PINARRAYD_SOURCE_DIR}/pinarrayd.toml")

# Streamed plans end to end: the planner service -> LCM -> the daemon's sim bus (needs planners/).
if(TARGET pinarray_planners)
  add_executable(test_stream_e2e test_stream_e2e.cpp)
  target_link_libraries(test_stream_e2e PRIVATE pinarrayd_lib pinarray_planners GTest::gtest_main)
  target_compile_options(test_stream_e2e PRIVATE ${PINARRAY_WARNINGS})
  gtest_discover_tests(test_stream_e2e TEST_PREFIX "daemon." DISCOVERY_TIMEOUT 30
                       PROPERTIES LABELS "planners")
  # Streams with 5 % of datagrams dropped (nftables, in a network namespace of the test's own).
  add_executable(test_stream_loss test_stream_loss.cpp)
  target_link_libraries(test_stream_loss PRIVATE pinarrayd_lib pinarray_planners GTest::gtest)
  target_compile_options(test_stream_loss PRIVATE ${PINARRAY_WARNINGS})
  gtest_discover_tests(test_stream_loss TEST_PREFIX "daemon." DISCOVERY_TIMEOUT 30
                       PROPERTIES LABELS "planners")
  # Not a test: request -> first frame on the bus, whole vs streamed (docs/bench/stream.md).
  add_executable(bench_stream bench_stream.cpp)
  target_link_libraries(bench_stream PRIVATE pinarrayd_lib pinarray_planners)
  target_include_directories(bench_stream SYSTEM PRIVATE ${CLI11_INCLUDE})
  target_compile_options(bench_stream PRIVATE ${PINARRAY_WARNINGS})
endif()

# The LCM bytes -> validation -> frame path under ASan/UBSan: the daemon's validation sources
# and the shared C core compiled again with the sanitizers (the generated LCM types are headers).
set(fuzz_srcs fuzz_plan_path.cpp ${PINARRAYD_SOURCE_DIR}/src/plan_validate.cpp
    ${PINARRAYD_SOURCE_DIR}/src/layout.cpp)
get_target_property(core_dir pinarray_core SOURCE_DIR)
foreach(c protocol term_eval term_tables module_core)
  list(APPEND fuzz_srcs ${core_dir}/src/${c}.c)
endforeach()
add_executable(fuzz_plan_path_asan ${fuzz_srcs})
target_include_directories(fuzz_plan_path_asan PRIVATE ${PINARRAYD_SOURCE_DIR}/src ${core_dir}/include)
target_link_libraries(fuzz_plan_path_asan PRIVATE pinarray_lcmtypes GTest::gtest_main)
target_compile_options(fuzz_plan_path_asan PRIVATE -fsanitize=address,undefined -fno-sanitize-recover=all
                       -fno-omit-frame-pointer -O1)
target_link_options(fuzz_plan_path_asan PRIVATE -fsanitize=address,undefined)
set_source_files_properties(fuzz_plan_path.cpp ${PINARRAYD_SOURCE_DIR}/src/plan_validate.cpp
                            ${PINARRAYD_SOURCE_DIR}/src/layout.cpp PROPERTIES COMPILE_OPTIONS "${PINARRAY_WARNINGS}")
add_test(NAME daemon.fuzz_plan_path_asan COMMAND fuzz_plan_path_asan)
set_tests_properties(daemon.fuzz_plan_path_asan PROPERTIES TIMEOUT 120 LABELS "sanitize"
                     ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")

# The whole daemon under ASan/UBSan, soaked at line rate with valid, invalid and garbage messages
# (soak_daemon.cpp; 60 s in ctest, 10 min by hand: docs/benchmarks.md, *Soak*). UBSan's vptr
# check is off: it reports lcm-cpp's own dispatch (lcm-cpp-impl.hpp, cb_func) on a subscription
# that ASan sees as live; every other check is on.
set(soak_srcs soak_daemon.cpp)
foreach(s bus clock can_timing sim_bus socketcan_bus scheduler cpu_latency layout plan_validate
          plan_prep config notify daemon)
  list(APPEND soak_srcs ${PINARRAYD_SOURCE_DIR}/src/${s}.cpp)
endforeach()
foreach(c protocol term_eval term_tables module_core)
  list(APPEND soak_srcs ${core_dir}/src/${c}.c)
endforeach()
add_executable(soak_daemon_asan ${soak_srcs})
target_include_directories(soak_daemon_asan PRIVATE ${PINARRAYD_SOURCE_DIR}/src ${core_dir}/include
                           ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(soak_daemon_asan SYSTEM PRIVATE ${PINARRAYD_TOMLPP_INCLUDE}
                           ${CLI11_INCLUDE} ${BOOST_LOCKFREE_INCLUDE})
target_link_libraries(soak_daemon_asan PRIVATE pinarray_lcmtypes systemd Threads::Threads
                      GTest::gtest)
target_compile_options(soak_daemon_asan PRIVATE -fsanitize=address,undefined -fno-sanitize=vptr -fno-sanitize-recover=all
                       -fno-omit-frame-pointer -O1)
target_link_options(soak_daemon_asan PRIVATE -fsanitize=address,undefined)
# The same soak without the sanitizers: its RSS is the daemon's (ASan's quarantine is not).
add_executable(soak_daemon soak_daemon.cpp)
target_link_libraries(soak_daemon PRIVATE pinarrayd_lib)
target_include_directories(soak_daemon PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(soak_daemon SYSTEM PRIVATE ${CLI11_INCLUDE})
target_link_libraries(soak_daemon PRIVATE GTest::gtest)
target_compile_options(soak_daemon PRIVATE ${PINARRAY_WARNINGS})
add_test(NAME daemon.soak_60s_asan COMMAND soak_daemon_asan --seconds 60)
set_tests_properties(daemon.soak_60s_asan PROPERTIES TIMEOUT 300 LABELS "sanitize"
                     ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")

# READY/WATCHDOG against the real binary.
add_executable(test_notify test_notify.cpp)
target_link_libraries(test_notify PRIVATE GTest::gtest_main)
target_compile_options(test_notify PRIVATE ${PINARRAY_WARNINGS})
target_compile_definitions(test_notify PRIVATE PINARRAYD_BIN="$<TARGET_FILE:pinarrayd>")
add_dependencies(test_notify pinarrayd)
gtest_discover_tests(test_notify TEST_PREFIX "daemon." DISCOVERY_TIMEOUT 30)

# End to end on the sim bus with the Python client over real LCM multicast.
add_test(NAME daemon.e2e_sim_python_client
         COMMAND ${PINARRAY_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/e2e_sim.py $<TARGET_FILE:pinarrayd>
                 ${CMAKE_CURRENT_SOURCE_DIR}/../../tools/clients/send_plan.py)
set_tests_properties(daemon.e2e_sim_python_client PROPERTIES TIMEOUT 90
                     ENVIRONMENT "PYTHONPATH=${PINARRAY_LCM_PYTHONPATH}")

# The systemd unit: systemd-analyze verify (the unit as installed, binary path rewritten to the
# build tree so the check finds an executable).
find_program(SYSTEMD_ANALYZE systemd-analyze)
if(SYSTEMD_ANALYZE)
  add_test(NAME daemon.systemd_unit_verify
           COMMAND ${CMAKE_COMMAND} -DANALYZE=${SYSTEMD_ANALYZE}
                   -DUNIT=${CMAKE_BINARY_DIR}/daemon/pinarrayd.service -DBIN=$<TARGET_FILE:pinarrayd>
                   -DOUT=${CMAKE_CURRENT_BINARY_DIR}/unit-verify
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/verify_unit.cmake)
endif()
if(SYSTEMD_ANALYZE)
  # Exposure of the hardened unit must stay <= 3.0 (threshold is in tenths).
  add_test(NAME daemon.systemd_unit_security
           COMMAND ${SYSTEMD_ANALYZE} security --offline=true --threshold=30 --no-pager
                   ${CMAKE_CURRENT_BINARY_DIR}/unit-verify/pinarrayd.service)
  set_tests_properties(daemon.systemd_unit_security PROPERTIES DEPENDS daemon.systemd_unit_verify)
endif()

# AF_CAN tests on vcan0 (skip here: no AF_CAN; run in the qemu VM by tests/vcan/run.sh, and
# natively where vcan0 exists). One at a time: they all share vcan0.
foreach(t vcan_codec vcan_timing vcan_delay vcan_faults)
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE pinarray::core pinarray_lcmtypes pinarrayd_process
                                     GTest::gtest_main Threads::Threads)
  target_compile_options(${t} PRIVATE ${PINARRAY_WARNINGS})
  target_compile_definitions(${t} PRIVATE PINARRAYD_BIN="$<TARGET_FILE:pinarrayd>")
  add_dependencies(${t} pinarrayd)
  gtest_discover_tests(${t} TEST_PREFIX "daemon." DISCOVERY_TIMEOUT 30
                       PROPERTIES RESOURCE_LOCK vcan LABELS vcan)
  pinarray_vcan_test(${t})
endforeach()
# The ENOBUFS flood needs sch_tbf in the VM (tests/vcan loads CAN modules only so far).
add_executable(vcan_enobufs vcan_enobufs.cpp)
target_link_libraries(vcan_enobufs PRIVATE pinarray::core pinarray_lcmtypes pinarrayd_process
                                           GTest::gtest_main Threads::Threads)
target_compile_options(vcan_enobufs PRIVATE ${PINARRAY_WARNINGS})
target_compile_definitions(vcan_enobufs PRIVATE PINARRAYD_BIN="$<TARGET_FILE:pinarrayd>")
add_dependencies(vcan_enobufs pinarrayd)
gtest_discover_tests(vcan_enobufs TEST_PREFIX "daemon." DISCOVERY_TIMEOUT 30
                     PROPERTIES RESOURCE_LOCK vcan LABELS vcan)
option(PINARRAY_VCAN_TBF "the vcan VM loads sch_tbf: run the daemon's ENOBUFS flood there" ON)
if(PINARRAY_VCAN_TBF)
  pinarray_vcan_test(vcan_enobufs)
endif()

# Benchmarks (not ctest): build/tests/daemon/bench_daemon [--no-realtime]; see docs/bench/daemon.md.
add_executable(bench_daemon bench_daemon.cpp)
target_link_libraries(bench_daemon PRIVATE pinarrayd_lib)
target_include_directories(bench_daemon SYSTEM PRIVATE ${CLI11_INCLUDE})
target_compile_options(bench_daemon PRIVATE ${PINARRAY_WARNINGS})
