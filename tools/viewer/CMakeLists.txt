# pinarray-viewer (height maps of array_state_t: OpenCV window or PNG frames) and the recording /
# replay wrappers around lcm-logger and lcm-logplayer.
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs highgui)
find_package(CLI11 CONFIG REQUIRED)
add_library(pinarray_viewer_render STATIC height_map.cpp)
target_include_directories(pinarray_viewer_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(pinarray_viewer_render SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(pinarray_viewer_render PUBLIC ${OpenCV_LIBS} pinarray_lcmtypes)
target_compile_options(pinarray_viewer_render PRIVATE ${PINARRAY_WARNINGS})

add_executable(pinarray-viewer pinarray_viewer.cpp)
target_link_libraries(pinarray-viewer PRIVATE pinarray_viewer_render CLI11::CLI11)
target_compile_options(pinarray-viewer PRIVATE ${PINARRAY_WARNINGS})
install(TARGETS pinarray-viewer RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(PROGRAMS pinarray-record pinarray-replay DESTINATION ${CMAKE_INSTALL_BINDIR})
