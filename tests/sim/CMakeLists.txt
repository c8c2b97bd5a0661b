# Simulator and experiment tests: motor/PID sanity, delay experiments, shape characterization,
# and the SocketCAN (vcan) hardware-in-the-loop attachment in the VM.
add_executable(test_sim_motor test_motor.cpp)
target_link_libraries(test_sim_motor PRIVATE pinarray_sim GTest::gtest_main)
target_compile_options(test_sim_motor PRIVATE ${PINARRAY_WARNINGS})
gtest_discover_tests(test_sim_motor)
