# Planner tests: C++ (gtest) and the Python float64 references (pytest against numpy/scipy).
add_executable(test_planners test_planners.cpp test_fork_join.cpp)
target_link_libraries(test_planners PRIVATE pinarray_planners GTest::gtest_main)
target_include_directories(test_planners PRIVATE ${CMAKE_SOURCE_DIR}/planners/src)  # fork_join.hpp
target_compile_options(test_planners PRIVATE ${PINARRAY_WARNINGS})
gtest_discover_tests(test_planners DISCOVERY_TIMEOUT 60 PROPERTIES LABELS planners)

add_test(NAME planners_python_reference
         COMMAND ${PINARRAY_PYTHON} -m pytest -q ${CMAKE_CURRENT_SOURCE_DIR}/test_reference.py
                 -p no:cacheprovider)
set_tests_properties(planners_python_reference PROPERTIES LABELS planners
  ENVIRONMENT "PINARRAY_PLAN=$<TARGET_FILE:pinarray-plan>;PYTHONPATH=${CMAKE_SOURCE_DIR}/planners/scripts:${PINARRAY_LCM_PYTHONPATH}")

# The planners' hot loops are multiversioned for x86-64 only (planners/src/simd.hpp); the Pi is
# aarch64. Where the cross compiler is installed (scripts/install-deps.sh does on amd64), every
# planner source is compiled for aarch64 with the project's warnings as errors.
find_program(PINARRAY_AARCH64_CXX aarch64-linux-gnu-g++)
if(PINARRAY_AARCH64_CXX AND NOT CMAKE_SYSTEM_PROCESSOR MATCHES "aarch64|arm64")
  find_package(OpenCV REQUIRED COMPONENTS core)
  file(GLOB PA_AARCH64_SOURCES ${CMAKE_SOURCE_DIR}/planners/src/*.cpp)
  set(PA_AARCH64_FLAGS -std=gnu++17 -O0 ${PINARRAY_WARNINGS} -Wno-psabi
      -I${CMAKE_SOURCE_DIR}/planners/include -I${CMAKE_SOURCE_DIR}/firmware/include
      -isystem ${EIGEN3_INCLUDE_DIRS} -isystem ${CMAKE_BINARY_DIR}/lcmtypes/cpp)
  foreach(d IN LISTS OpenCV_INCLUDE_DIRS)
    list(APPEND PA_AARCH64_FLAGS -isystem ${d})
  endforeach()
  configure_file(compile_aarch64.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/compile_aarch64.cmake @ONLY)
  add_test(NAME planners_compile_aarch64
           COMMAND ${CMAKE_COMMAND} -P ${CMAKE_CURRENT_BINARY_DIR}/compile_aarch64.cmake)
  set_tests_properties(planners_compile_aarch64 PROPERTIES LABELS planners)
endif()
