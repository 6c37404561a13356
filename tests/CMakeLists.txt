# Three layers of tests:
#   core.*            GoogleTest on the C++ core (no Python)
#   python.*          pytest on plain Python: the binding and the add-on logic that needs no bpy
#   blender.<ver>.*   pytest inside real Blender, through the installed extension zip
find_package(GTest REQUIRED)
include(GoogleTest)

file(GLOB _core_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/native/*.cpp)
add_executable(sts_core_tests ${_core_tests})
target_link_libraries(sts_core_tests PRIVATE spacetime_sketch_core GTest::gtest_main)
target_compile_options(sts_core_tests PRIVATE ${STS_WARNINGS})
target_compile_definitions(sts_core_tests PRIVATE STS_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")
gtest_discover_tests(sts_core_tests TEST_PREFIX core. DISCOVERY_TIMEOUT 60)

add_test(NAME python.plain
  COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
set_tests_properties(python.plain PROPERTIES
  ENVIRONMENT "PYTHONPATH=$<TARGET_FILE_DIR:spacetime_sketch_native>;STS_SOURCE_DIR=${CMAKE_SOURCE_DIR}")

# Blender tests: one Blender process per test file, each in every Blender of STS_BLENDER_LABELS,
# all using the extension as installed from the zip into a throwaway BLENDER_USER_RESOURCES.
file(GLOB _blender_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/blender/test_*.py)
foreach(label IN LISTS STS_BLENDER_LABELS)
  set(blender ${STS_BLENDER_${label}})
  set(user ${CMAKE_BINARY_DIR}/blender-user/${label})
  add_test(NAME blender.${label}.install
    COMMAND ${CMAKE_COMMAND} -DBLENDER=${blender} -DUSER_RESOURCES=${user} -DZIP=${STS_ZIP}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/tools/install_extension.cmake)
  set_tests_properties(blender.${label}.install PROPERTIES FIXTURES_SETUP blender_${label})
  foreach(test_file IN LISTS _blender_tests)
    cmake_path(GET test_file STEM name)
    add_test(NAME blender.${label}.${name}
      COMMAND ${CMAKE_COMMAND} -E env BLENDER_USER_RESOURCES=${user} STS_SOURCE_DIR=${CMAKE_SOURCE_DIR}
              STS_TEST_TMP=${CMAKE_BINARY_DIR}/test-tmp/${label}/${name}
              ${blender} -b --python-exit-code 1 -P ${CMAKE_CURRENT_SOURCE_DIR}/blender/run.py -- ${test_file})
    set_tests_properties(blender.${label}.${name} PROPERTIES FIXTURES_REQUIRED blender_${label}
      LABELS blender TIMEOUT 900)
  endforeach()
endforeach()
