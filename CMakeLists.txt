cmake_minimum_required(VERSION 3.25)

# Space-Time Sketch: the C++ core, its pybind11 module, the extension zip, and every test.
# Built by scikit-build-core (SKBUILD) it is the module alone, for one wheel.

option(STS_BUILD_PYTHON "Build the pybind11 module" ON)
option(STS_BUILD_TESTS "Build the tests" ON)
option(STS_BLENDER "With real Blender: the extension zip, the Blender tests and the demo" ON)
if(SKBUILD)
  set(STS_BUILD_PYTHON ON)
  set(STS_BUILD_TESTS OFF)
endif()

# Before project(): it needs make and the compiler, which a fresh machine may lack too.
if(NOT SKBUILD)
  include(tests/tools/host_deps.cmake)  # the Debian packages the build needs, installed when missing
endif()

project(spacetime_sketch VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(STS_WARNINGS -Wall -Wextra -Wpedantic)
option(STS_WERROR "Treat warnings as errors" OFF)
if(STS_WERROR)
  list(APPEND STS_WARNINGS -Werror)
endif()

if(STS_BUILD_PYTHON)
  # Here, not in native/: the tests use the interpreter too.
  find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
endif()
add_subdirectory(native)

if(NOT STS_BUILD_TESTS)
  return()
endif()

enable_testing()
if(STS_BLENDER AND NOT STS_BUILD_PYTHON)
  message(FATAL_ERROR "STS_BLENDER needs STS_BUILD_PYTHON: the extension holds the pybind11 module. "
                      "For the core and its tests alone, pass -DSTS_BLENDER=OFF -DSTS_BUILD_PYTHON=OFF")
endif()
if(STS_BLENDER)
  include(native/packaging/Blender.cmake)
endif()
add_subdirectory(tests)
