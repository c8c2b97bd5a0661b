# Planners: shape -> ordered list of frames (DCT, matching pursuit, RBF, wave, sequential), the
# pinarray-plan tool and service, and their benchmarks.
pkg_check_modules(FFTW3 REQUIRED IMPORTED_TARGET fftw3)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 CONFIG REQUIRED)

add_library(pinarray_planners STATIC
  src/shapes.cpp src/predict.cpp src/quantize.cpp src/sequential.cpp src/dct.cpp src/gabor.cpp
  src/mp.cpp src/mp2d.cpp src/omp.cpp src/rbf.cpp src/wave.cpp src/planner.cpp src/report.cpp
  src/plan_io.cpp src/fork_join.cpp)
target_include_directories(pinarray_planners PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(pinarray_planners PUBLIC pinarray::core Eigen3::Eigen pinarray_lcmtypes
                                        nlohmann_json::nlohmann_json
                                        PRIVATE PkgConfig::FFTW3 ${OpenCV_LIBS})
target_include_directories(pinarray_planners SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
# -ffp-contract=off: no fused multiply-adds, even in the AVX-512 clones (which have FMA) or on the
# Pi (where it is the baseline), so a plan is the same on every machine (simd.hpp).
target_compile_options(pinarray_planners PRIVATE ${PINARRAY_WARNINGS} -ffp-contract=off)
set_target_properties(pinarray_planners PROPERTIES POSITION_INDEPENDENT_CODE ON)
add_library(pinarray::planners ALIAS pinarray_planners)

# The plot is drawn by matplotlib in the project's venv; the paths are baked in at build time and
# can be overridden at run time (PINARRAY_PYTHON, PINARRAY_PLOT_SCRIPT).
add_executable(pinarray-plan apps/pinarray_plan.cpp)
target_link_libraries(pinarray-plan PRIVATE pinarray_planners CLI11::CLI11)
target_compile_definitions(pinarray-plan PRIVATE
  PINARRAY_PYTHON_DEFAULT="${PINARRAY_PYTHON}"
  PINARRAY_PLOT_SCRIPT_DEFAULT="${CMAKE_CURRENT_SOURCE_DIR}/scripts/plot_errors.py")
target_compile_options(pinarray-plan PRIVATE ${PINARRAY_WARNINGS})
install(TARGETS pinarray-plan pinarray_planners RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})

add_executable(bench_planners bench/bench_planners.cpp)
target_link_libraries(bench_planners PRIVATE pinarray_planners benchmark::benchmark PkgConfig::FFTW3)
target_compile_options(bench_planners PRIVATE ${PINARRAY_WARNINGS})

# The matching pursuit's inner loops (window fills, filter banks, quadratic forms) are written to
# be vectorized; -O2's cheap cost model leaves them scalar. -Wno-psabi: their 4-lane vector
# helpers are always inlined (into each target_clones clone), so the AVX argument ABI GCC warns
# about is never used across a call.
set_source_files_properties(src/mp.cpp PROPERTIES COMPILE_OPTIONS "-O3;-Wno-psabi")
set_source_files_properties(src/mp2d.cpp PROPERTIES COMPILE_OPTIONS "-O3;-Wno-psabi")
set_source_files_properties(src/quantize.cpp PROPERTIES COMPILE_OPTIONS "-Wno-psabi")
