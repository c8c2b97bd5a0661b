# Python-side protocol tests (pytest via ctest) and the cross-language LCM test.
# tests/golden is not in tests/CMakeLists.txt's list, so it is added from here (once).
if(NOT TARGET test_golden)
  add_subdirectory(${CMAKE_CURRENT_SOURCE_DIR}/../golden ${CMAKE_CURRENT_BINARY_DIR}/../golden)
endif()
find_package(nlohmann_json 3 REQUIRED)

get_filename_component(repo ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)
# pinarray_proto from the source tree, the lcm-gen package `pinarray` from the build tree;
# no bytecode or pytest cache is written into the source tree.
set(py_env "PYTHONPATH=${repo}/python:${PINARRAY_LCM_PYTHONPATH}" "PYTHONDONTWRITEBYTECODE=1"
           "PINARRAY_GOLDEN_JSON=${PINARRAY_GOLDEN_JSON}" "PINARRAY_DBC=${repo}/docs/pinarray.dbc"
           "PINARRAY_PROTOCOL_H=${repo}/firmware/include/pinarray/protocol.h"
           "PINARRAY_DBC_ALL_NODES=${PINARRAY_DBC_ALL_NODES}")

# One ctest per pytest file, so a failure names its concern.
foreach(t dbc_golden codec_golden layout_hash candump)
  add_test(NAME python_${t}
    COMMAND ${PINARRAY_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/test_${t}.py
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(python_${t} PROPERTIES ENVIRONMENT "${py_env}" LABELS python)
endforeach()

# The LCM test needs a multicast route (the default route is enough; else lo, as root).
add_test(NAME lcm_multicast_route COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/ensure_multicast_route.sh)
set_tests_properties(lcm_multicast_route PROPERTIES FIXTURES_SETUP lcm_multicast)

add_executable(test_lcm_plan test_lcm_plan.cpp)
target_link_libraries(test_lcm_plan PRIVATE pinarray_layout_table pinarray_lcmtypes
                                            nlohmann_json::nlohmann_json GTest::gtest_main)
target_compile_definitions(test_lcm_plan PRIVATE PINARRAY_PYTHON="${PINARRAY_PYTHON}"
  PINARRAY_PUBLISHER="${CMAKE_CURRENT_SOURCE_DIR}/lcm_publish_plan.py")
target_compile_options(test_lcm_plan PRIVATE ${PINARRAY_WARNINGS})
add_test(NAME lcm_python_plan_to_cpp COMMAND test_lcm_plan)
set_tests_properties(lcm_python_plan_to_cpp PROPERTIES ENVIRONMENT "${py_env}"
                     FIXTURES_REQUIRED lcm_multicast LABELS "python;lcm" TIMEOUT 60)
