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
