# simavr tests of the real firmware .elf (needs libsimavr-dev).
find_library(SIMAVR_LIB simavr)
find_path(SIMAVR_INCLUDE simavr/sim_avr.h)
if(NOT SIMAVR_LIB OR NOT SIMAVR_INCLUDE)
  message(STATUS "simavr not found: firmware simavr tests skipped")
  return()
endif()
add_executable(nano_sim_test nano_sim_test.c harness.c mcp2515_sim.c can_bits.c)
target_include_directories(nano_sim_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${SIMAVR_INCLUDE})
target_link_libraries(nano_sim_test PRIVATE ${SIMAVR_LIB} pinarray_nano_logic pinarray_motor_model m)
# simavr's headers are not -Wpedantic/-Wconversion clean (zero-length arrays, int narrowing).
target_compile_options(nano_sim_test PRIVATE -Wall -Wextra -Werror -Wno-unused-parameter)
add_dependencies(nano_sim_test pinarray_nano_fw)
set(elf ${PINARRAY_NANO_ELF})
add_test(NAME simavr.boot COMMAND nano_sim_test ${elf} boot)
add_test(NAME simavr.control COMMAND nano_sim_test ${elf} control 0 0 ${PINARRAY_NANO_CPR})
# Goals of issue 5: evaluation <= 400 and RX interrupt -> accumulator <= 1000 cycles per form.
add_test(NAME simavr.cycles COMMAND nano_sim_test ${elf} cycles)
# 10,000 back-to-back frames at 1 Mbit/s, encoder at 50 rev/s x CPR: 0 overflows, exact sum.
add_test(NAME simavr.stream COMMAND nano_sim_test ${elf} stream 10000 50 ${PINARRAY_NANO_CPR})
set_tests_properties(simavr.boot simavr.control simavr.cycles simavr.stream
                     PROPERTIES LABELS "firmware;simavr" TIMEOUT 120)
