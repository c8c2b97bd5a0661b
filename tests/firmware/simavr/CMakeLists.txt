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
add_executable(nano_sim_golden nano_sim_golden.cpp harness.c mcp2515_sim.c)
target_include_directories(nano_sim_golden PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${SIMAVR_INCLUDE})
target_link_libraries(nano_sim_golden PRIVATE ${SIMAVR_LIB} pinarray_nano_logic
                                              pinarray_motor_model nlohmann_json::nlohmann_json m)
target_compile_options(nano_sim_golden PRIVATE -Wall -Wextra -Werror -Wno-unused-parameter)
add_dependencies(nano_sim_golden pinarray_nano_fw)
set(elf ${PINARRAY_NANO_ELF})
add_test(NAME simavr.boot COMMAND nano_sim_test ${elf} boot)
add_test(NAME simavr.stats COMMAND nano_sim_test ${elf} stats)
add_test(NAME simavr.control COMMAND nano_sim_test ${elf} control 0 0 ${PINARRAY_NANO_CPR})
# Issue 5's cycle goals (evaluation <= 400, RX interrupt -> accumulator <= 1000 per form): asserted
# where met, elsewhere a REGRESSION GUARD (measured + 5 %), see docs/bench/firmware.md.
add_test(NAME simavr.cycles_regression COMMAND nano_sim_test ${elf} cycles)
# The Gabor1D envelope's assembly (term_gauss_avr.S) equals its C reference in the chip.
get_filename_component(fw_dir ${elf} DIRECTORY)
add_test(NAME simavr.gauss_asm_equals_c COMMAND nano_sim_test ${fw_dir}/pa-gauss-check.elf gauss)
# Every golden term vector through the real .elf: accumulator == the vector's value.
add_test(NAME simavr.golden COMMAND nano_sim_golden ${elf}
         ${CMAKE_CURRENT_SOURCE_DIR}/../../golden/vectors.json)
# 10,000 back-to-back frames at 1 Mbit/s, encoder at 50 rev/s x CPR: the goal (0 RX overflows,
# accumulator == the host prediction exactly) for real 16x16 plans (dct2d + mp), every form
# alone, the six in turn, and random terms of every form with every field random ("random":
# the AVR build's arithmetic against the host's over the parameter space).
set(plan ${CMAKE_CURRENT_SOURCE_DIR}/data/plan16x16.frames)
add_test(NAME simavr.stream_plan16x16
         COMMAND nano_sim_test ${elf} stream 10000 50 ${PINARRAY_NANO_CPR} ${plan})
foreach(mix six random T_DCT1D T_DCT2D T_GABOR1D T_GABOR2D T_RBF T_WAVE)
  string(TOLOWER ${mix} name)
  string(REPLACE "t_" "" name ${name})
  add_test(NAME simavr.stream_${name}
           COMMAND nano_sim_test ${elf} stream 10000 50 ${PINARRAY_NANO_CPR} ${mix})
  list(APPEND streams simavr.stream_${name})
endforeach()
set_tests_properties(simavr.boot simavr.stats simavr.control simavr.cycles_regression simavr.golden
                     simavr.gauss_asm_equals_c
                     simavr.stream_plan16x16 ${streams}
                     PROPERTIES LABELS "firmware;simavr" TIMEOUT 120)
