# All tests. Each folder registers its own ctest tests; vcan/ comes last because it collects the
# AF_CAN test binaries the other folders declare (property PINARRAY_VCAN_TESTS) for the VM.
include(GoogleTest)
set_property(GLOBAL PROPERTY PINARRAY_VCAN_TESTS "")

# pinarray_vcan_test(<target>): a test executable that needs AF_CAN. It runs natively through
# ctest where vcan0 can be created, and always inside the vcan VM (tests/vcan/run.sh).
function(pinarray_vcan_test target)
  set_property(GLOBAL APPEND PROPERTY PINARRAY_VCAN_TESTS $<TARGET_FILE:${target}>)
endfunction()

foreach(sub protocol golden python daemon firmware planners sim tracker)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt AND NOT "tests/${sub}" IN_LIST PINARRAY_SKIP)
    add_subdirectory(${sub})
  endif()
endforeach()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/vcan/CMakeLists.txt AND NOT "tests/vcan" IN_LIST PINARRAY_SKIP)
  add_subdirectory(vcan)
endif()

# cmake --install works and installs what a user of the stack needs.
set(PINARRAY_INSTALL_EXPECT include/pinarray/protocol.h include/pinarray/term_eval.h
    include/pinarray/plan_t.hpp lib/libpinarray_core.a bin/pinarray-demo
    share/pinarray/lcmtypes/pinarray_plan_t.lcm)
if(TARGET pinarrayd)
  list(APPEND PINARRAY_INSTALL_EXPECT sbin/pinarrayd lib/systemd/system/pinarrayd.service
       etc/pinarray/pinarrayd.toml)
endif()
add_test(NAME install_tree
         COMMAND ${CMAKE_COMMAND} -DBUILD=${CMAKE_BINARY_DIR} -DPREFIX=${CMAKE_BINARY_DIR}/install-test
                 "-DEXPECT=${PINARRAY_INSTALL_EXPECT}" -P ${CMAKE_CURRENT_SOURCE_DIR}/install/check_install.cmake)

# One .clang-format for all C and C++ (run `clang-format -i` on a file to fix it).
add_test(NAME clang_format COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/format/check_format.sh
                                   ${PROJECT_SOURCE_DIR})

# The README's first command (`./dev.sh run`) starts the binary this build makes.
if(TARGET pinarray-demo)
  add_test(NAME dev_sh_runs_the_demo
           COMMAND sh -c "grep -q 'exec \"$BUILD/tools/demo/pinarray-demo\"' \"$0\" && test -x \"$1\""
                   ${PROJECT_SOURCE_DIR}/dev.sh $<TARGET_FILE:pinarray-demo>)
endif()
