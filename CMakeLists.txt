# pinarray: the open control stack for robotic surfaces (host build; the AVR firmware builds as
# an external project with its own toolchain file when avr-gcc is present).
cmake_minimum_required(VERSION 3.20)
project(pinarray VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(PINARRAY_SANITIZE "Build an extra ASan/UBSan variant of the codec tests" ON)
option(PINARRAY_FIRMWARE "Build the AVR firmware when avr-gcc is found" ON)
set(PINARRAY_SKIP "" CACHE STRING "Parts to leave out of this build, e.g. \"planners;tests/vcan\"")

include(GNUInstallDirs)
include(CTest)

# Warnings as errors on our own code (not on generated LCM code or third-party headers).
set(PINARRAY_WARNINGS -Wall -Wextra -Wpedantic -Werror -Wshadow -Wconversion -Wno-sign-conversion)
set(PINARRAY_C_WARNINGS -Wall -Wextra -Wpedantic -Werror -Wshadow -Wconversion -Wno-sign-conversion)

find_package(PkgConfig REQUIRED)
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
find_package(Threads REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter)

# The venv made by scripts/install-deps.sh holds cantools, numpy, scipy, lcm for Python tests.
set(PINARRAY_PYTHON "${CMAKE_SOURCE_DIR}/.venv/bin/python" CACHE FILEPATH "Python with the tools' requirements")

# Parts, in data-path order: frame layout → LCM types → planners → daemon → tools → tests.
add_subdirectory(firmware)
add_subdirectory(lcmtypes)
foreach(part planners daemon tracker tools tests)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt" AND NOT part IN_LIST PINARRAY_SKIP)
    add_subdirectory(${part})
  endif()
endforeach()
