# Codec and term-evaluation tests of the shared frame layout (tests/protocol).
add_executable(test_protocol test_codec.cpp test_term_eval.cpp test_module_core.cpp)
target_link_libraries(test_protocol PRIVATE pinarray::core GTest::gtest_main)
target_compile_options(test_protocol PRIVATE ${PINARRAY_WARNINGS} -Wno-conversion)
gtest_discover_tests(test_protocol DISCOVERY_TIMEOUT 60)

# The same codec tests with the shared C compiled under ASan + UBSan (bad input never reads out
# of bounds, no undefined behaviour on any of the random frames).
if(PINARRAY_SANITIZE)
  set(core_src ${PROJECT_SOURCE_DIR}/firmware/src)
  add_executable(test_protocol_asan test_codec.cpp ${core_src}/protocol.c ${core_src}/term_eval.c
                                    ${core_src}/term_tables.c ${core_src}/module_core.c)
  target_include_directories(test_protocol_asan PRIVATE ${PROJECT_SOURCE_DIR}/firmware/include)
  target_compile_options(test_protocol_asan PRIVATE -fsanitize=address,undefined
                                                    -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_link_options(test_protocol_asan PRIVATE -fsanitize=address,undefined)
  target_link_libraries(test_protocol_asan PRIVATE GTest::gtest_main)
  add_test(NAME protocol_asan_ubsan COMMAND test_protocol_asan)
endif()

# The committed lookup tables are exactly what tools/gen_tables.py prints.
add_test(NAME term_tables_up_to_date
         COMMAND ${CMAKE_COMMAND} -DPY=${Python3_EXECUTABLE}
                 -DGEN=${PROJECT_SOURCE_DIR}/tools/gen_tables.py
                 -DCOMMITTED=${PROJECT_SOURCE_DIR}/firmware/src/term_tables.c
                 -DOUT=${CMAKE_CURRENT_BINARY_DIR}/term_tables.c
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_generated.cmake)
