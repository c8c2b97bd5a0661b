# SocketCAN on real vcan: the smoke test, the raw round-trip benchmark, and the lists of AF_CAN
# test binaries (and the data they read) that tests/vcan/run.sh copies into the qemu VM.

# The smoke test: raw AF_CAN sockets on vcan0/vcan1 (loopback, filters, timestamps, drop counter,
# error frames, every message kind through pa_encode/pa_decode) and LCM multicast on loopback.
# It skips where the kernel has no AF_CAN (this machine) and runs natively where vcan0 exists.
add_executable(vcan_socketcan_smoke vcan_socketcan_smoke.cpp)
target_link_libraries(vcan_socketcan_smoke PRIVATE pinarray::core PkgConfig::LCM GTest::gtest_main)
target_compile_options(vcan_socketcan_smoke PRIVATE ${PINARRAY_WARNINGS})
# RESOURCE_LOCK: every test that sends on vcan0 sees every other test's frames; never run two at
# once (the daemon's vcan tests should take the same lock).
gtest_discover_tests(vcan_socketcan_smoke DISCOVERY_TIMEOUT 60
                     PROPERTIES RESOURCE_LOCK vcan LABELS vcan)
pinarray_vcan_test(vcan_socketcan_smoke)

# Raw frame round trip with no scheduler in between (run.sh --bench; results in docs/bench/vcan.md).
add_executable(vcan_raw_rtt vcan_raw_rtt.cpp)
target_link_libraries(vcan_raw_rtt PRIVATE Threads::Threads)
target_compile_options(vcan_raw_rtt PRIVATE ${PINARRAY_WARNINGS})
set_property(GLOBAL APPEND PROPERTY PINARRAY_VCAN_BENCHES $<TARGET_FILE:vcan_raw_rtt>)

# What run.sh reads, one item a line. PINARRAY_VCAN_TESTS holds $<TARGET_FILE:...> expressions,
# so the lists are written at generate time. Two optional lists other folders may append to with
# set_property(GLOBAL APPEND PROPERTY <name> ...):
#   PINARRAY_VCAN_DATA     files or folders a test reads at run time (absolute paths; copied to
#                          the same path in the VM)
#   PINARRAY_VCAN_MODULES  extra kernel modules to load in the VM (names, e.g. sch_netem)
foreach(list TESTS BENCHES DATA MODULES)
  get_property(items GLOBAL PROPERTY PINARRAY_VCAN_${list})
  string(TOLOWER ${list} name)
  set(content "")
  if(items)
    set(content "$<JOIN:${items},\n>\n")
  endif()
  file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/vcan_${name}.txt CONTENT "${content}")
endforeach()
