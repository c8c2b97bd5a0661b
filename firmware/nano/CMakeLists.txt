# Nano module firmware: the hardware-free logic as a host library (for the tests), and the AVR
# firmware as an ExternalProject cross-built with avr-toolchain.cmake.
add_library(pinarray_nano_logic STATIC logic/module.c logic/pid.c logic/config.c
                                       logic/can_setup.c)
target_include_directories(pinarray_nano_logic PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/logic)
target_link_libraries(pinarray_nano_logic PUBLIC pinarray::core)
target_compile_options(pinarray_nano_logic PRIVATE ${PINARRAY_C_WARNINGS})
set_target_properties(pinarray_nano_logic PROPERTIES C_STANDARD 99 C_EXTENSIONS OFF)

include(ExternalProject)
set(PA_NANO_CPR 280 CACHE STRING "encoder counts per lead-screw revolution (firmware default)")
set(PA_NANO_FW_DIR ${CMAKE_CURRENT_BINARY_DIR}/avr)
ExternalProject_Add(pinarray_nano_fw
  SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/avr
  BINARY_DIR ${PA_NANO_FW_DIR}
  CMAKE_ARGS -DCMAKE_TOOLCHAIN_FILE=${CMAKE_CURRENT_SOURCE_DIR}/avr-toolchain.cmake
             -DCMAKE_BUILD_TYPE=Release -DPA_NANO_CPR=${PA_NANO_CPR}
  BUILD_ALWAYS ON
  INSTALL_COMMAND ""
  BUILD_BYPRODUCTS ${PA_NANO_FW_DIR}/pinarray-nano.elf ${PA_NANO_FW_DIR}/pinarray-nano.hex
                   ${PA_NANO_FW_DIR}/size-report.txt)
# For tests/firmware/simavr: where the real firmware lands.
set(PINARRAY_NANO_ELF ${PA_NANO_FW_DIR}/pinarray-nano.elf CACHE INTERNAL "")
set(PINARRAY_NANO_CPR ${PA_NANO_CPR} CACHE INTERNAL "")

# `cmake --build build --target flash` (PORT=/dev/ttyUSB1 BAUD=57600 to override).
add_custom_target(flash
  COMMAND ${CMAKE_COMMAND} --build ${PA_NANO_FW_DIR} --target flash
  DEPENDS pinarray_nano_fw USES_TERMINAL VERBATIM)
