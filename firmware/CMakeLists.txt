# Shared C99 parts (frame layout, term evaluation, module core) for the host, and the Nano
# firmware when avr-gcc is present.
add_library(pinarray_core STATIC src/protocol.c src/term_eval.c src/term_tables.c
                                 src/module_core.c)
target_include_directories(pinarray_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                                $<INSTALL_INTERFACE:include>)
target_compile_options(pinarray_core PRIVATE ${PINARRAY_C_WARNINGS})
set_target_properties(pinarray_core PROPERTIES C_STANDARD 99 C_EXTENSIONS OFF POSITION_INDEPENDENT_CODE ON)
add_library(pinarray::core ALIAS pinarray_core)
install(TARGETS pinarray_core ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/pinarray DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

# The header and the shared C compile for the ATmega328P with warnings as errors: a build step,
# not a promise (the full firmware is in nano/).
find_program(AVR_GCC avr-gcc)
if(AVR_GCC AND PINARRAY_FIRMWARE)
  set(avr_objs "")
  foreach(src protocol term_eval term_tables module_core)
    set(obj ${CMAKE_CURRENT_BINARY_DIR}/avr-check/${src}.o)
    add_custom_command(OUTPUT ${obj}
      COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_CURRENT_BINARY_DIR}/avr-check
      COMMAND ${AVR_GCC} -std=c99 -mmcu=atmega328p -Os -Wall -Wextra -Werror -Wpedantic
              -I${CMAKE_CURRENT_SOURCE_DIR}/include -c ${CMAKE_CURRENT_SOURCE_DIR}/src/${src}.c -o ${obj}
      DEPENDS src/${src}.c include/pinarray/protocol.h include/pinarray/term_eval.h
              include/pinarray/module_core.h src/term_tables.h
      COMMENT "avr-gcc -std=c99 -Werror: ${src}.c")
    list(APPEND avr_objs ${obj})
  endforeach()
  add_custom_target(pinarray_avr_check ALL DEPENDS ${avr_objs})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/nano/CMakeLists.txt)
    add_subdirectory(nano)
  endif()
endif()
