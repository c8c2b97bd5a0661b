# Golden vectors: the C codec and pa_eval reproduce tests/golden/vectors.json, also under sanitizers.
find_package(nlohmann_json 3 REQUIRED)

add_executable(test_golden test_golden.cpp)
target_link_libraries(test_golden PRIVATE pinarray_layout_table nlohmann_json::nlohmann_json
                                          GTest::gtest_main)
target_compile_definitions(test_golden PRIVATE PINARRAY_GOLDEN_JSON="${PINARRAY_GOLDEN_JSON}")
target_compile_options(test_golden PRIVATE ${PINARRAY_WARNINGS})
gtest_discover_tests(test_golden TEST_PREFIX "golden." DISCOVERY_TIMEOUT 30)

# golden_asan: its own sanitized copy of the shared C sources (pinarray_core is not sanitized).
if(PINARRAY_SANITIZE)
  get_filename_component(fw ${CMAKE_CURRENT_SOURCE_DIR}/../../firmware ABSOLUTE)
  set(san -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_executable(golden_asan test_golden_asan.cpp ${fw}/src/protocol.c ${fw}/src/term_eval.c
                             ${fw}/src/term_tables.c)
  target_include_directories(golden_asan PRIVATE ${fw}/include ${fw}/src
                                                 ${CMAKE_CURRENT_SOURCE_DIR}/../../tools/protocol)
  target_link_libraries(golden_asan PRIVATE nlohmann_json::nlohmann_json GTest::gtest_main)
  target_compile_definitions(golden_asan PRIVATE PINARRAY_GOLDEN_JSON="${PINARRAY_GOLDEN_JSON}")
  target_compile_options(golden_asan PRIVATE ${san} -O1
                         $<$<COMPILE_LANGUAGE:CXX>:${PINARRAY_WARNINGS}>
                         $<$<COMPILE_LANGUAGE:C>:${PINARRAY_C_WARNINGS}>)
  target_link_options(golden_asan PRIVATE ${san})
  set_source_files_properties(${fw}/src/protocol.c ${fw}/src/term_eval.c ${fw}/src/term_tables.c
                              PROPERTIES LANGUAGE C)
  add_test(NAME golden_asan COMMAND golden_asan)
  set_tests_properties(golden_asan PROPERTIES
    ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
endif()
