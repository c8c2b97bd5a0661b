# pinarrayd: the realtime daemon that owns the CAN bus (SocketCAN or the embedded simulated bus).
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
find_package(CLI11 CONFIG QUIET)  # header-only; found by path when Debian ships no config
find_path(TOMLPP_INCLUDE toml++/toml.h REQUIRED)
find_path(CLI11_INCLUDE CLI/CLI.hpp REQUIRED)
find_path(BOOST_LOCKFREE_INCLUDE boost/lockfree/spsc_queue.hpp REQUIRED)  # header-only

set(PINARRAYD_SOURCES
  src/bus.cpp src/clock.cpp src/can_timing.cpp src/sim_bus.cpp src/socketcan_bus.cpp src/scheduler.cpp
  src/cpu_latency.cpp
  src/layout.cpp src/plan_validate.cpp src/plan_prep.cpp src/config.cpp src/notify.cpp src/daemon.cpp)

add_library(pinarrayd_lib STATIC ${PINARRAYD_SOURCES})
target_include_directories(pinarrayd_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_include_directories(pinarrayd_lib SYSTEM PRIVATE ${TOMLPP_INCLUDE} ${CLI11_INCLUDE})
target_include_directories(pinarrayd_lib SYSTEM PUBLIC ${BOOST_LOCKFREE_INCLUDE})
target_link_libraries(pinarrayd_lib PUBLIC pinarray::core pinarray_lcmtypes PkgConfig::SYSTEMD Threads::Threads)
target_compile_options(pinarrayd_lib PRIVATE ${PINARRAY_WARNINGS})

add_executable(pinarrayd src/main.cpp)
target_link_libraries(pinarrayd PRIVATE pinarrayd_lib)
target_compile_options(pinarrayd PRIVATE ${PINARRAY_WARNINGS})

# Start and stop a pinarrayd from a program (tests, experiments, demo): this build's binary,
# else the one in PATH.
add_library(pinarrayd_process STATIC client/daemon_process.cpp)
target_include_directories(pinarrayd_process PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/client/include)
target_compile_definitions(pinarrayd_process PRIVATE
  PINARRAY_PINARRAYD_BUILD="$<TARGET_FILE:pinarrayd>")
target_compile_options(pinarrayd_process PRIVATE ${PINARRAY_WARNINGS})

# Sources the sanitizer fuzz build compiles again with -fsanitize (tests/daemon).
set(PINARRAYD_SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR} CACHE INTERNAL "")
set(PINARRAYD_TOMLPP_INCLUDE ${TOMLPP_INCLUDE} CACHE INTERNAL "")

install(TARGETS pinarrayd RUNTIME DESTINATION ${CMAKE_INSTALL_SBINDIR})
configure_file(pinarrayd.service.in ${CMAKE_CURRENT_BINARY_DIR}/pinarrayd.service @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/pinarrayd.service DESTINATION lib/systemd/system)
install(FILES pinarrayd.toml DESTINATION ${CMAKE_INSTALL_SYSCONFDIR}/pinarray)
