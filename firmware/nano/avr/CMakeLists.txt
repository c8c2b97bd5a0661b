# The Nano firmware as its own CMake project (cross build with ../avr-toolchain.cmake); the
# host build runs it as an ExternalProject from ../CMakeLists.txt.
cmake_minimum_required(VERSION 3.20)
project(pinarray_nano C ASM)

set(PA_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../../..)
set(PA_NANO_CPR 280 CACHE STRING "encoder counts per lead-screw revolution")
set(PA_NANO_CAN_KBPS 1000 CACHE STRING "default CAN bit rate, kbit/s")
set(PA_NANO_XTAL_MHZ 16 CACHE STRING "default MCP2515 crystal, MHz")
set(PA_NANO_OPT -O2 CACHE STRING "optimisation (-O2: the receive path is cycle-bound)")
# Build variants for comparison: PA_SPI_POLLED (SPIF-polled drain instead of the timed one),
# PA_RX_TERMS_IN_MAIN (terms through the ring like every frame), PA_GAUSS_PERIOD_C (the
# Gabor1D envelope in C instead of term_gauss_avr.S). A ;-list.
set(PA_NANO_DEFINES "" CACHE STRING "extra compile definitions (variants, see above)")
set(CMAKE_C_FLAGS_RELEASE "-DNDEBUG") # PA_NANO_OPT alone decides the optimisation

set(fw_sources
    main.c spi.c mcp2515.c encoder.c motor.c tick.c eeprom_store.c stack_paint.c
    ../logic/module.c ../logic/pid.c ../logic/config.c ../logic/can_setup.c
    # The shared module core, unchanged (owned by the foundation).
    ${PA_ROOT}/firmware/src/protocol.c ${PA_ROOT}/firmware/src/term_eval.c
    ${PA_ROOT}/firmware/src/term_tables.c ${PA_ROOT}/firmware/src/module_core.c
    ${PA_ROOT}/firmware/src/term_gauss_avr.S)

add_executable(pinarray-nano.elf ${fw_sources})
# The codec is off the hot path (terms are evaluated from the frame bytes, pa_eval_data):
# optimized for size it is 6 kB smaller (pa_encode's per-field code at -O2 is 7 kB).
set_source_files_properties(${PA_ROOT}/firmware/src/protocol.c PROPERTIES COMPILE_OPTIONS -Os)
target_include_directories(pinarray-nano.elf PRIVATE . ../logic ${PA_ROOT}/firmware/include
                                                      ${PA_ROOT}/firmware/src)
target_compile_definitions(pinarray-nano.elf PRIVATE PA_NANO_CPR=${PA_NANO_CPR}
                           PA_NANO_CAN_KBPS=${PA_NANO_CAN_KBPS} PA_NANO_XTAL_MHZ=${PA_NANO_XTAL_MHZ}
                           ${PA_NANO_DEFINES})
target_compile_options(pinarray-nano.elf PRIVATE -std=c99 ${PA_NANO_OPT} -g -Wall -Wextra -Werror
                       -Wpedantic -ffunction-sections -fdata-sections)
target_link_options(pinarray-nano.elf PRIVATE -Wl,--gc-sections -Wl,--undefined=pa_probe -Wl,-Map=${CMAKE_CURRENT_BINARY_DIR}/pinarray-nano.map)

# The envelope's assembly against its C reference, run in simavr (nano_sim_test gauss).
add_executable(pa-gauss-check.elf gauss_check.c ${PA_ROOT}/firmware/src/term_eval.c
               ${PA_ROOT}/firmware/src/term_tables.c ${PA_ROOT}/firmware/src/term_gauss_avr.S)
target_include_directories(pa-gauss-check.elf PRIVATE ${PA_ROOT}/firmware/include
                                                      ${PA_ROOT}/firmware/src)
target_compile_definitions(pa-gauss-check.elf PRIVATE PA_GAUSS_CHECK)
target_compile_options(pa-gauss-check.elf PRIVATE -std=c99 ${PA_NANO_OPT} -g -Wall -Wextra -Werror
                       -Wpedantic -ffunction-sections -fdata-sections)
target_link_options(pa-gauss-check.elf PRIVATE -Wl,--gc-sections -Wl,--undefined=pa_probe)

set(elf ${CMAKE_CURRENT_BINARY_DIR}/pinarray-nano.elf)
set(hex ${CMAKE_CURRENT_BINARY_DIR}/pinarray-nano.hex)
set(report ${CMAKE_CURRENT_BINARY_DIR}/size-report.txt)
add_custom_command(TARGET pinarray-nano.elf POST_BUILD
  COMMAND ${CMAKE_OBJCOPY} -O ihex -R .eeprom ${elf} ${hex}
  COMMAND ${CMAKE_COMMAND} -DELF=${elf} -DSIZE=${AVR_SIZE} -DNM=${AVR_NM} -DOUT=${report}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/size_report.cmake
  COMMENT "pinarray-nano: .hex and size report"
  VERBATIM)

# cmake --build <dir> --target flash   (PORT=/dev/ttyUSB0 by default; tries the new Nano
# bootloader's 115200 baud, then the old one's 57600; BAUD=... forces one).
add_custom_target(flash
  COMMAND ${CMAKE_COMMAND} -DHEX=${hex} -P ${CMAKE_CURRENT_SOURCE_DIR}/flash.cmake
  DEPENDS pinarray-nano.elf USES_TERMINAL VERBATIM)
