# pinarray-demo: the README's main job (pinarrayd on its simulated array + the simulator's
# delay experiments), built when the daemon, planners and experiments are part of the build.
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
if(NOT (TARGET pinarrayd AND TARGET pinarray_planners AND TARGET pinarray_experiments))
  message(STATUS "pinarray-demo needs daemon/, planners/ and tools/experiments: not built")
  return()
endif()
add_executable(pinarray-demo pinarray_demo.cpp daemon_session.cpp delay_section.cpp)
target_link_libraries(pinarray-demo PRIVATE pinarray_planners pinarray_experiments
                      pinarray_lcmtypes CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_options(pinarray-demo PRIVATE ${PINARRAY_WARNINGS})
target_compile_definitions(pinarray-demo PRIVATE
  PINARRAY_DAEMON_PATH="$<TARGET_FILE:pinarrayd>"
  PINARRAY_PLOT_SCRIPT="${PROJECT_SOURCE_DIR}/planners/scripts/plot_errors.py"
  PINARRAY_DELAY_PLOT_SCRIPT="${PROJECT_SOURCE_DIR}/tools/experiments/scripts/plot_delay.py")
add_dependencies(pinarray-demo pinarrayd)
install(TARGETS pinarray-demo RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The main job itself, shortened, as a test: every displayed shape must equal the planners'
# prediction bit for bit (issue 4's end-to-end check) and the delays must match the paper.
add_test(NAME demo_main_job COMMAND pinarray-demo --quick --check --out ${CMAKE_CURRENT_BINARY_DIR}/out)
set_tests_properties(demo_main_job PROPERTIES TIMEOUT 600 LABELS demo RUN_SERIAL ON)
