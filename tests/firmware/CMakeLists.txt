# Tests of the Nano module firmware: host GoogleTest of the logic, and the real .elf in simavr.
find_package(nlohmann_json REQUIRED)
add_library(pinarray_motor_model STATIC motor_model.c)
target_include_directories(pinarray_motor_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(pinarray_motor_model PRIVATE ${PINARRAY_C_WARNINGS})
target_link_libraries(pinarray_motor_model PUBLIC m)

add_executable(test_nano_logic test_module.cpp test_term_fast.cpp term_eval_ref.c)
# term_tables.h (the tables' declarations) is private to firmware/src.
target_include_directories(test_nano_logic PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}
                                                   ${CMAKE_SOURCE_DIR}/tests/protocol
                                                   ${PROJECT_SOURCE_DIR}/firmware/src)
target_link_libraries(test_nano_logic PRIVATE pinarray_nano_logic pinarray_motor_model
                                              nlohmann_json::nlohmann_json GTest::gtest_main)
target_compile_options(test_nano_logic PRIVATE ${PINARRAY_WARNINGS})
target_compile_definitions(test_nano_logic PRIVATE
  PA_GOLDEN_JSON="${CMAKE_CURRENT_SOURCE_DIR}/../golden/vectors.json")
gtest_discover_tests(test_nano_logic)

if(TARGET pinarray_nano_fw AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/simavr/CMakeLists.txt)
  add_subdirectory(simavr)
endif()
