# The core library (C++20, Eigen, no Python) and its pybind11 module.
# Eigen 3.4 (bookworm, trixie) to 5.x (sid). No version in find_package: Eigen 3.4's version file
# rejects ranges and Eigen 5 is not "same major" as 3.4.
find_package(Eigen3 REQUIRED NO_MODULE)
if(Eigen3_VERSION VERSION_LESS 3.4)
  message(FATAL_ERROR "Eigen 3.4 or newer is needed, found ${Eigen3_VERSION}")
endif()

file(GLOB _core_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(spacetime_sketch_core STATIC ${_core_sources})
target_include_directories(spacetime_sketch_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
find_package(Threads REQUIRED)
target_link_libraries(spacetime_sketch_core PUBLIC Eigen3::Eigen Threads::Threads)
target_compile_features(spacetime_sketch_core PUBLIC cxx_std_20)
set_target_properties(spacetime_sketch_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(spacetime_sketch_core PRIVATE ${STS_WARNINGS})

if(STS_BUILD_PYTHON)
  find_package(pybind11 2.10 CONFIG REQUIRED)
  pybind11_add_module(spacetime_sketch_native MODULE NO_EXTRAS python/module.cpp)
  target_sources(spacetime_sketch_native PRIVATE python/convert.cpp python/pending.cpp python/buffer_pool.cpp
                                         python/key_fit_binding.cpp)
  target_link_libraries(spacetime_sketch_native PRIVATE spacetime_sketch_core)
  target_compile_definitions(spacetime_sketch_native PRIVATE STS_VERSION="${PROJECT_VERSION}")
  target_compile_options(spacetime_sketch_native PRIVATE ${STS_WARNINGS})
  if(SKBUILD)
    install(TARGETS spacetime_sketch_native LIBRARY DESTINATION .)
  endif()
endif()
