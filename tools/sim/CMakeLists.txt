# pinarray-sim and libpinarray_sim: N virtual modules (the Nano firmware's module logic compiled
# for the host + an N20 motor / lead-screw model) on simulated CAN buses or a SocketCAN bus.
find_package(CLI11 CONFIG REQUIRED)

# The firmware's module logic: its own host library where the firmware part is configured (it
# needs avr-gcc), else the same C sources compiled here.
if(TARGET pinarray_nano_logic)
  set(PINARRAY_SIM_LOGIC pinarray_nano_logic)
else()
  set(logic ${CMAKE_SOURCE_DIR}/firmware/nano/logic)
  add_library(pinarray_sim_logic STATIC ${logic}/module.c ${logic}/pid.c ${logic}/config.c
                                        ${logic}/can_setup.c)
  target_include_directories(pinarray_sim_logic PUBLIC ${logic})
  target_link_libraries(pinarray_sim_logic PUBLIC pinarray::core)
  set_target_properties(pinarray_sim_logic PROPERTIES C_STANDARD 99 C_EXTENSIONS OFF
                                                      POSITION_INDEPENDENT_CODE ON)
  set(PINARRAY_SIM_LOGIC pinarray_sim_logic)
endif()

add_library(pinarray_sim STATIC src/motor.cpp src/can_bus.cpp src/module.cpp src/array.cpp
            src/lcm_state.cpp src/plan_runner.cpp src/socketcan_port.cpp
            ${CMAKE_SOURCE_DIR}/daemon/src/can_timing.cpp)
target_include_directories(pinarray_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                        PRIVATE ${CMAKE_SOURCE_DIR}/daemon/src)
target_link_libraries(pinarray_sim PUBLIC pinarray::core ${PINARRAY_SIM_LOGIC} Eigen3::Eigen
                                          pinarray_lcmtypes)
target_compile_options(pinarray_sim PRIVATE ${PINARRAY_WARNINGS})
add_library(pinarray::sim ALIAS pinarray_sim)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/apps/pinarray_sim.cpp)
add_executable(pinarray-sim apps/pinarray_sim.cpp)
target_link_libraries(pinarray-sim PRIVATE pinarray_sim CLI11::CLI11 Threads::Threads)
target_compile_options(pinarray-sim PRIVATE ${PINARRAY_WARNINGS})
install(TARGETS pinarray-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

# Simulated-time / wall-time ratio (docs/bench/sim.md).
add_executable(bench_sim bench/bench_sim.cpp)
target_link_libraries(bench_sim PRIVATE pinarray_sim benchmark::benchmark)
target_compile_options(bench_sim PRIVATE ${PINARRAY_WARNINGS})
