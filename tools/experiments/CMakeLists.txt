# The paper's experiments on the simulated array: delay scaling (pinarray-delay) and shape
# characterization (pinarray-shapes), as a library the demo calls and as executables.
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
pkg_check_modules(FFTW3 REQUIRED IMPORTED_TARGET fftw3)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
set(experiments_src src/ncc.cpp src/delay.cpp src/report_file.cpp src/fleet.cpp src/netns_hosts.cpp
                    src/delay_daemons.cpp)
if(TARGET pinarray_planners)
  list(APPEND experiments_src src/shape_char.cpp)
endif()
add_library(pinarray_experiments STATIC ${experiments_src})
target_include_directories(pinarray_experiments PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(pinarray_experiments PUBLIC pinarray_sim nlohmann_json::nlohmann_json
                                           pinarray_lcmtypes pinarrayd_process
                                           PRIVATE PkgConfig::FFTW3 Eigen3::Eigen)
# The daemons backend starts this build's pinarrayd (pinarrayd_process knows where it is).
add_dependencies(pinarray_experiments pinarrayd)
if(TARGET pinarray_planners)
  target_link_libraries(pinarray_experiments PUBLIC pinarray_planners)
  target_compile_definitions(pinarray_experiments PUBLIC PINARRAY_HAVE_PLANNERS=1)
endif()
target_compile_options(pinarray_experiments PRIVATE ${PINARRAY_WARNINGS})
target_compile_definitions(pinarray_experiments PRIVATE PINARRAY_PYTHON_DEFAULT="${PINARRAY_PYTHON}")
add_library(pinarray::experiments ALIAS pinarray_experiments)

set(PINARRAY_EXPERIMENT_SCRIPTS ${CMAKE_CURRENT_SOURCE_DIR}/scripts CACHE INTERNAL "")
add_executable(pinarray-delay apps/pinarray_delay.cpp)
target_link_libraries(pinarray-delay PRIVATE pinarray_experiments CLI11::CLI11)
target_compile_definitions(pinarray-delay PRIVATE
  PINARRAY_PYTHON_DEFAULT="${PINARRAY_PYTHON}"
  PINARRAY_DELAY_PLOT_DEFAULT="${CMAKE_CURRENT_SOURCE_DIR}/scripts/plot_delay.py")
target_compile_options(pinarray-delay PRIVATE ${PINARRAY_WARNINGS})
install(TARGETS pinarray-delay RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

if(TARGET pinarray_planners)
  add_executable(pinarray-shapes apps/pinarray_shapes.cpp)
  target_link_libraries(pinarray-shapes PRIVATE pinarray_experiments CLI11::CLI11)
  target_compile_definitions(pinarray-shapes PRIVATE
    PINARRAY_PYTHON_DEFAULT="${PINARRAY_PYTHON}"
    PINARRAY_SHAPES_PLOT_DEFAULT="${CMAKE_CURRENT_SOURCE_DIR}/scripts/plot_shapes.py")
  target_compile_options(pinarray-shapes PRIVATE ${PINARRAY_WARNINGS})
  install(TARGETS pinarray-shapes RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
