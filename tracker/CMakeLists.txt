# Gaussian tracker: ball detection (OpenCV), calibration, estimation, the RBF controller, the
# simulated camera + ball, the pinarray-tracker app and its benchmark.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d video aruco)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
add_library(pinarray_tracker STATIC
  src/camera_model.cpp src/renderer.cpp src/detector.cpp src/calibration.cpp src/frame_source.cpp
  src/estimator.cpp src/trajectory.cpp src/controller.cpp src/surface.cpp src/ball_physics.cpp
  src/sim_camera.cpp src/tracker_loop.cpp src/closed_loop_sim.cpp src/plot.cpp)
target_include_directories(pinarray_tracker PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_include_directories(pinarray_tracker SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(pinarray_tracker PUBLIC pinarray::core pinarray_lcmtypes ${OpenCV_LIBS}
                                       nlohmann_json::nlohmann_json Threads::Threads)
target_compile_options(pinarray_tracker PRIVATE ${PINARRAY_WARNINGS})
add_library(pinarray::tracker ALIAS pinarray_tracker)

add_executable(pinarray-tracker apps/pinarray_tracker.cpp)
target_link_libraries(pinarray-tracker PRIVATE pinarray_tracker CLI11::CLI11)
target_compile_options(pinarray-tracker PRIVATE ${PINARRAY_WARNINGS})
install(TARGETS pinarray-tracker RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

add_executable(bench_tracker bench/bench_tracker.cpp)
target_link_libraries(bench_tracker PRIVATE pinarray_tracker benchmark::benchmark)
target_compile_options(bench_tracker PRIVATE ${PINARRAY_WARNINGS})
