# pinarray-demo: the README's main job.
find_package(CLI11 REQUIRED)
add_executable(pinarray-demo pinarray_demo.cpp)
target_link_libraries(pinarray-demo PRIVATE pinarray::core CLI11::CLI11)
target_compile_options(pinarray-demo PRIVATE ${PINARRAY_WARNINGS})
install(TARGETS pinarray-demo RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
add_test(NAME demo_runs COMMAND pinarray-demo)
set_tests_properties(demo_runs PROPERTIES PASS_REGULAR_EXPRESSION "T_WAVE, ok")
