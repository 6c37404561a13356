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

# Benchmarks print figures and ratios from one run; `cmake --build build --target bench` runs them.
# The ctest entry only checks that the benchmark runs (one repeat), never how fast.
add_executable(dloa_bench ${CMAKE_CURRENT_SOURCE_DIR}/bench/dloa_bench.cpp)
target_link_libraries(dloa_bench PRIVATE spacetime_sketch_core)
target_compile_options(dloa_bench PRIVATE ${STS_WARNINGS})
add_executable(key_fit_bench ${CMAKE_CURRENT_SOURCE_DIR}/bench/key_fit_bench.cpp)
target_link_libraries(key_fit_bench PRIVATE spacetime_sketch_core)
target_compile_options(key_fit_bench PRIVATE ${STS_WARNINGS})
add_executable(bake_bench ${CMAKE_CURRENT_SOURCE_DIR}/bench/bake_bench.cpp)
target_link_libraries(bake_bench PRIVATE spacetime_sketch_core)
target_compile_options(bake_bench PRIVATE ${STS_WARNINGS})
add_custom_target(bench COMMAND dloa_bench 25 COMMAND key_fit_bench 15 COMMAND bake_bench 15 USES_TERMINAL
  COMMENT "DLOA evaluation and key fit benchmarks")
add_test(NAME bench.dloa_runs COMMAND dloa_bench 1)
add_test(NAME bench.key_fit_runs COMMAND key_fit_bench 1)
add_test(NAME bench.bake_runs COMMAND bake_bench 1)

if(STS_BUILD_PYTHON)
  add_test(NAME python.plain
    COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(python.plain PROPERTIES
    ENVIRONMENT "PYTHONPATH=$<TARGET_FILE_DIR:spacetime_sketch_native>;SPACETIME_SKETCH_TEST_HOOKS=1;STS_SOURCE_DIR=${CMAKE_SOURCE_DIR};STS_CACHE_DIR=${STS_CACHE_DIR}")
endif()

if(NOT STS_BLENDER)
  return()
endif()

# The same core build and tests with each root's toolchain, warnings as errors:
# trixie: g++ 14, pybind11 2.13, Eigen 3.4, Python 3.13; sid: g++ 16, pybind11 3.1, Eigen 5.0, Python 3.14.
foreach(suite trixie sid)
  set(tree ${CMAKE_BINARY_DIR}/toolchain/${suite})
  add_test(NAME toolchain.${suite}
    COMMAND ${STS_TOOLS}/in-root.sh ${STS_CACHE_DIR}/roots/${suite} --bind ${CMAKE_SOURCE_DIR} --bind ${CMAKE_BINARY_DIR}
            --cwd ${CMAKE_BINARY_DIR} -- bash -c
            "set -e; cmake -S ${CMAKE_SOURCE_DIR} -B ${tree} -DSTS_BLENDER=OFF -DSTS_HOST_DEPS=OFF -DSTS_WERROR=ON -DCMAKE_BUILD_TYPE=Release >/dev/null; cmake --build ${tree} -j2 >${tree}.log 2>&1 || { cat ${tree}.log; exit 1; }; ctest --test-dir ${tree} -j2 --output-on-failure")
  set_tests_properties(toolchain.${suite} PROPERTIES TIMEOUT 900 LABELS toolchain)
endforeach()

# The README's two commands on a clean Debian 12 machine (tests/tools/clean-machine.sh): a bookworm
# root with only g++, cmake and python3 (debootstrap, cached next to the Blender roots), a copy of the
# checkout at /root/spacetime-sketch, `cmake --workflow --preset demo` then `--preset test` there, with
# these Blender roots reused. Not a ctest entry (it runs the whole suite inside): `cmake --build build
# --target clean-machine`, after the test command in CI. Only with the Debian roots (no custom BLENDER).
if(NOT BLENDER_EXECUTABLE)
  add_custom_target(clean-machine
    COMMAND ${CMAKE_COMMAND} -E env SPACETIME_SKETCH_CACHE=${STS_CACHE_DIR}
            ${STS_TOOLS}/clean-machine.sh ${CMAKE_SOURCE_DIR}
    COMMENT "The README's two commands in a clean Debian 12 root (long: builds and tests everything inside)"
    USES_TERMINAL VERBATIM)
  add_dependencies(clean-machine provision_sid provision_trixie)
endif()

# Blender tests: one Blender process per test file, each in every Blender of STS_BLENDER_LABELS,
# all using the extension as installed from the zip into a throwaway BLENDER_USER_RESOURCES.
file(GLOB _blender_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/blender/test_*.py)
file(GLOB _blender_gui_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/blender/gui_test_*.py)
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
      COMMAND ${CMAKE_COMMAND} -E env BLENDER_USER_RESOURCES=${user} STS_SOURCE_DIR=${CMAKE_SOURCE_DIR} SPACETIME_SKETCH_TEST_HOOKS=1
              STS_TEST_TMP=${CMAKE_BINARY_DIR}/test-tmp/${label}/${name}
              ${blender} -b --python-exit-code 1 -P ${CMAKE_CURRENT_SOURCE_DIR}/blender/run.py -- ${test_file})
    set_tests_properties(blender.${label}.${name} PROPERTIES FIXTURES_REQUIRED blender_${label}
      LABELS blender TIMEOUT 900)
  endforeach()
  if(STS_BLENDER_GUI_${label})
    foreach(test_file IN LISTS _blender_gui_tests)
      cmake_path(GET test_file STEM name)
      add_test(NAME blender.${label}.${name}
        COMMAND ${CMAKE_COMMAND} -E env BLENDER_USER_RESOURCES=${user} STS_SOURCE_DIR=${CMAKE_SOURCE_DIR} SPACETIME_SKETCH_TEST_HOOKS=1
                STS_TEST_TMP=${CMAKE_BINARY_DIR}/test-tmp/${label}/${name}
                ${STS_BLENDER_GUI_${label}} -P ${CMAKE_CURRENT_SOURCE_DIR}/blender/run_gui.py -- ${test_file})
      set_tests_properties(blender.${label}.${name} PROPERTIES FIXTURES_REQUIRED blender_${label}
        LABELS "blender;gui" TIMEOUT 300 RUN_SERIAL ON)
    endforeach()
  endif()
endforeach()

# A file saved in 4.3 opened in 5.2: its stored motions read whole and re-bake (two steps, one test).
if("5.2" IN_LIST STS_BLENDER_LABELS AND "4.3" IN_LIST STS_BLENDER_LABELS)
  set(_cross ${CMAKE_BINARY_DIR}/test-tmp/cross/motions-4.3.blend)
  add_test(NAME blender.4.3-to-5.2.motions
    COMMAND ${CMAKE_COMMAND} -DFILE=${_cross} -DSOURCE=${CMAKE_SOURCE_DIR} -DRUN=${CMAKE_CURRENT_SOURCE_DIR}/blender/run.py
            -DMAKE_BLENDER=${STS_BLENDER_4.3} -DMAKE_TEST=${CMAKE_CURRENT_SOURCE_DIR}/blender/cross_make_motion_file.py
            -DMAKE_USER=${CMAKE_BINARY_DIR}/blender-user/4.3
            -DREAD_BLENDER=${STS_BLENDER_5.2} -DREAD_TEST=${CMAKE_CURRENT_SOURCE_DIR}/blender/cross_read_motion_file.py
            -DREAD_USER=${CMAKE_BINARY_DIR}/blender-user/5.2
            -P ${CMAKE_CURRENT_SOURCE_DIR}/tools/cross_version.cmake)
  set_tests_properties(blender.4.3-to-5.2.motions PROPERTIES FIXTURES_REQUIRED "blender_4.3;blender_5.2"
    LABELS blender TIMEOUT 600)
endif()

# The Blender-side benchmark: an end-to-end bake against the floor of writing the same keys and against
# Blender's Spline IK baked with nla.bake, through the extension as installed from the zip, in every
# Blender. `cmake --build build --target bench-blender` prints its figures; the ctest entry runs it once
# in a tiny size to check that it runs and writes what it should (never on time).
set(_bench_blender_script ${CMAKE_CURRENT_SOURCE_DIR}/bench/blender_bake_bench.py)
# The Rigify spine's bake against the metarig's (issue 12, point 6): the ratio printed, never failed on.
set(_bench_rigify_spine_script ${CMAKE_CURRENT_SOURCE_DIR}/bench/rigify_spine_bench.py)
# A refined motion (wave, twist, a looping secondary line) against its curve alone (issue 13, point 7).
set(_bench_refined_script ${CMAKE_CURRENT_SOURCE_DIR}/bench/refined_bench.py)
set(_bench_blender_commands)
set(_bench_blender_depends extension_zip)
foreach(label IN LISTS STS_BLENDER_LABELS)
  set(user ${CMAKE_BINARY_DIR}/bench-user/${label})
  list(APPEND _bench_blender_commands
    COMMAND ${CMAKE_COMMAND} -DBLENDER=${STS_BLENDER_${label}} -DUSER_RESOURCES=${user} -DZIP=${STS_ZIP}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/tools/install_extension.cmake
    COMMAND ${CMAKE_COMMAND} -E env BLENDER_USER_RESOURCES=${user} STS_SOURCE_DIR=${CMAKE_SOURCE_DIR} SPACETIME_SKETCH_TEST_HOOKS=1
            ${STS_BLENDER_${label}} -b --python-exit-code 1 -P ${_bench_blender_script} -- --repeats 7
    COMMAND ${CMAKE_COMMAND} -E env BLENDER_USER_RESOURCES=${user} STS_SOURCE_DIR=${CMAKE_SOURCE_DIR}
            ${STS_BLENDER_${label}} -b --python-exit-code 1 -P ${_bench_rigify_spine_script} -- --repeats 7
    COMMAND ${CMAKE_COMMAND} -E env BLENDER_USER_RESOURCES=${user} STS_SOURCE_DIR=${CMAKE_SOURCE_DIR}
            ${STS_BLENDER_${label}} -b --python-exit-code 1 -P ${_bench_refined_script} -- --repeats 9)
  list(APPEND _bench_blender_depends ${STS_BLENDER_${label}_DEPENDS})
endforeach()
add_custom_target(bench-blender ${_bench_blender_commands} USES_TERMINAL VERBATIM
  COMMENT "Blender bake benchmark (each Blender in turn)")
add_dependencies(bench-blender ${_bench_blender_depends})
list(GET STS_BLENDER_LABELS 0 _bench_label)
add_test(NAME bench.blender_bake_runs
  COMMAND ${CMAKE_COMMAND} -E env BLENDER_USER_RESOURCES=${CMAKE_BINARY_DIR}/blender-user/${_bench_label}
          STS_SOURCE_DIR=${CMAKE_SOURCE_DIR}
          ${STS_BLENDER_${_bench_label}} -b --python-exit-code 1 -P ${_bench_blender_script}
          -- --repeats 1 --frames 12 --bones 4 --points 40)
set_tests_properties(bench.blender_bake_runs PROPERTIES FIXTURES_REQUIRED blender_${_bench_label}
  LABELS "blender;bench" TIMEOUT 300)
add_test(NAME bench.rigify_spine_runs
  COMMAND ${CMAKE_COMMAND} -E env BLENDER_USER_RESOURCES=${CMAKE_BINARY_DIR}/blender-user/${_bench_label}
          STS_SOURCE_DIR=${CMAKE_SOURCE_DIR}
          ${STS_BLENDER_${_bench_label}} -b --python-exit-code 1 -P ${_bench_rigify_spine_script}
          -- --repeats 1 --frames 12)
set_tests_properties(bench.rigify_spine_runs PROPERTIES FIXTURES_REQUIRED blender_${_bench_label}
  LABELS "blender;bench" TIMEOUT 300)
add_test(NAME bench.refined_runs
  COMMAND ${CMAKE_COMMAND} -E env BLENDER_USER_RESOURCES=${CMAKE_BINARY_DIR}/blender-user/${_bench_label}
          STS_SOURCE_DIR=${CMAKE_SOURCE_DIR}
          ${STS_BLENDER_${_bench_label}} -b --python-exit-code 1 -P ${_bench_refined_script}
          -- --repeats 1 --frames 40)
set_tests_properties(bench.refined_runs PROPERTIES FIXTURES_REQUIRED blender_${_bench_label}
  LABELS "blender;bench" TIMEOUT 300)

# The viewport overlay's cost per redraw (issue 14, point 7), in each Blender with a GUI (Xvfb):
# `cmake --build build --target bench-overlay` prints it; the ctest entry runs it small, once.
set(_bench_overlay_script ${CMAKE_CURRENT_SOURCE_DIR}/bench/overlay_bench.py)
set(_bench_overlay_commands)
foreach(label IN LISTS STS_BLENDER_LABELS)
  if(STS_BLENDER_GUI_${label})
    list(APPEND _bench_overlay_commands
      COMMAND ${CMAKE_COMMAND} -E env BLENDER_USER_RESOURCES=${CMAKE_BINARY_DIR}/blender-user/${label}
              STS_SOURCE_DIR=${CMAKE_SOURCE_DIR} ${STS_BLENDER_GUI_${label}} -P ${_bench_overlay_script})
    if(NOT _bench_overlay_smoke)  # (the first Blender with a GUI)
      add_test(NAME bench.overlay_runs
        COMMAND ${CMAKE_COMMAND} -E env BLENDER_USER_RESOURCES=${CMAKE_BINARY_DIR}/blender-user/${label}
                STS_SOURCE_DIR=${CMAKE_SOURCE_DIR} ${STS_BLENDER_GUI_${label}} -P ${_bench_overlay_script}
                -- --draws 6 --frames 30 --bones 4)
      set_tests_properties(bench.overlay_runs PROPERTIES FIXTURES_REQUIRED blender_${label}
        LABELS "blender;gui;bench" TIMEOUT 300 RUN_SERIAL ON)
      set(_bench_overlay_smoke ON)
    endif()
  endif()
endforeach()
if(_bench_overlay_commands)
  add_custom_target(bench-overlay ${_bench_overlay_commands} USES_TERMINAL VERBATIM
    COMMENT "Viewport overlay benchmark (each Blender with a GUI in turn)")
  add_dependencies(bench-overlay extension_zip)
endif()

# The demo: the bundled example shot baked headless by the installed extension's command line.
set(_demo ${CMAKE_BINARY_DIR}/demo)
add_custom_command(OUTPUT ${_demo}/demo.blend ${_demo}/demo.png
  COMMAND ${CMAKE_COMMAND} -E make_directory ${_demo}
  COMMAND ${STS_PACKAGING_BLENDER} -b --factory-startup --python-exit-code 1
          -P ${CMAKE_CURRENT_SOURCE_DIR}/demo/make_scene.py
          -- ${CMAKE_CURRENT_SOURCE_DIR}/data/strokes/loops2_steady.json ${_demo}/shot.blend
  COMMAND ${CMAKE_COMMAND} -DBLENDER=${STS_PACKAGING_BLENDER} -DUSER_RESOURCES=${_demo}/user -DZIP=${STS_ZIP}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/tools/install_extension.cmake
  COMMAND ${CMAKE_COMMAND} -E env BLENDER_USER_RESOURCES=${_demo}/user
          ${STS_PACKAGING_BLENDER} -b ${_demo}/shot.blend --command spacetime_sketch bake
          --stroke Stroke --armature Worm --chain spine.00:spine.07 --scene-range --output ${_demo}/demo.blend
  COMMAND ${STS_PACKAGING_BLENDER} -b --factory-startup --python-exit-code 1 ${_demo}/demo.blend
          -P ${CMAKE_CURRENT_SOURCE_DIR}/demo/render_png.py -- ${_demo}/demo.png 12
  DEPENDS ${STS_ZIP} ${CMAKE_CURRENT_SOURCE_DIR}/demo/make_scene.py ${CMAKE_CURRENT_SOURCE_DIR}/demo/render_png.py
          ${CMAKE_CURRENT_SOURCE_DIR}/data/strokes/loops2_steady.json
  COMMENT "Demo: bake the example shot headless, render build/demo/demo.png"
  VERBATIM)
add_custom_target(demo DEPENDS ${_demo}/demo.blend ${_demo}/demo.png)
add_dependencies(demo extension_zip)  # the zip is made in another directory

# The over-sketching picture: the recorded pen arc baked headless, then a key over-sketched at frame
# 49 (oversketch_scene.py draws it over the baked body, as an animator would; add-key registers it
# and re-bakes), rendered before and after as onion skins with frame 49 in focus, one above the other.
set(_over ${_demo}/oversketch)
set(_over_env ${CMAKE_COMMAND} -E env BLENDER_USER_RESOURCES=${_over}/user)
add_custom_command(OUTPUT ${_demo}/oversketch.png
  COMMAND ${CMAKE_COMMAND} -E make_directory ${_over}
  COMMAND ${STS_PACKAGING_BLENDER} -b --factory-startup --python-exit-code 1
          -P ${CMAKE_CURRENT_SOURCE_DIR}/demo/make_scene.py
          -- ${CMAKE_CURRENT_SOURCE_DIR}/data/strokes/arc_steady.json ${_over}/shot.blend --camera 0.65 0.5 16
  COMMAND ${CMAKE_COMMAND} -DBLENDER=${STS_PACKAGING_BLENDER} -DUSER_RESOURCES=${_over}/user -DZIP=${STS_ZIP}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/tools/install_extension.cmake
  COMMAND ${_over_env} ${STS_PACKAGING_BLENDER} -b ${_over}/shot.blend --command spacetime_sketch bake
          --stroke Stroke --armature Worm --chain spine.00:spine.07 --scene-range --output ${_over}/before.blend
  COMMAND ${_over_env} ${STS_PACKAGING_BLENDER} -b ${_over}/before.blend --python-exit-code 1
          -P ${CMAKE_CURRENT_SOURCE_DIR}/demo/oversketch_scene.py -- ${_over}/drawn.blend 49
  COMMAND ${_over_env} ${STS_PACKAGING_BLENDER} -b ${_over}/drawn.blend --command spacetime_sketch add-key
          --armature Worm --motion spine.00-spine.07 --stroke Stroke --layer Over-sketch --frame 49 --interval 25:73
          --output ${_over}/after.blend
  COMMAND ${STS_PACKAGING_BLENDER} -b --factory-startup --python-exit-code 1 ${_over}/before.blend
          -P ${CMAKE_CURRENT_SOURCE_DIR}/demo/render_png.py -- ${_over}/before.png 12 --size 1280x640 --highlight 49
          --label "the base stroke alone (frame 49 in focus)" --label-at bottom
  COMMAND ${STS_PACKAGING_BLENDER} -b --factory-startup --python-exit-code 1 ${_over}/after.blend
          -P ${CMAKE_CURRENT_SOURCE_DIR}/demo/render_png.py -- ${_over}/after.png 12 --size 1280x640 --highlight 49
          --label "with a key over-sketched at frame 49 (blue), blending over frames 25-73" --label-at bottom
  COMMAND ${STS_PACKAGING_BLENDER} -b --factory-startup --python-exit-code 1
          -P ${CMAKE_CURRENT_SOURCE_DIR}/demo/stack_png.py -- ${_demo}/oversketch.png ${_over}/before.png ${_over}/after.png
  DEPENDS ${STS_ZIP} ${CMAKE_CURRENT_SOURCE_DIR}/demo/make_scene.py ${CMAKE_CURRENT_SOURCE_DIR}/demo/render_png.py
          ${CMAKE_CURRENT_SOURCE_DIR}/demo/oversketch_scene.py ${CMAKE_CURRENT_SOURCE_DIR}/demo/stack_png.py
          ${CMAKE_CURRENT_SOURCE_DIR}/data/strokes/arc_steady.json
  COMMENT "Demo: over-sketch a key on the example arc headless, render build/demo/oversketch.png"
  VERBATIM)
add_custom_target(demo-oversketch DEPENDS ${_demo}/oversketch.png)
add_dependencies(demo-oversketch extension_zip)

# The production-rig picture: Rigify's Basic Human generated headless, its limbs posed in a leap
# (rigify_scene.py), its DEF spine baked along the recorded pen arc (arc-length timing: the spine
# keeps its length), rendered as onion skins with frame 49 in focus.
set(_rigify ${_demo}/rigify)
add_custom_command(OUTPUT ${_demo}/rigify.png
  COMMAND ${CMAKE_COMMAND} -E make_directory ${_rigify}
  COMMAND ${STS_PACKAGING_BLENDER} -b --factory-startup --python-exit-code 1
          -P ${CMAKE_CURRENT_SOURCE_DIR}/demo/rigify_scene.py
          -- ${CMAKE_CURRENT_SOURCE_DIR}/data/strokes/arc_steady.json ${_rigify}/shot.blend
  COMMAND ${CMAKE_COMMAND} -DBLENDER=${STS_PACKAGING_BLENDER} -DUSER_RESOURCES=${_rigify}/user -DZIP=${STS_ZIP}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/tools/install_extension.cmake
  COMMAND ${CMAKE_COMMAND} -E env BLENDER_USER_RESOURCES=${_rigify}/user
          ${STS_PACKAGING_BLENDER} -b ${_rigify}/shot.blend --command spacetime_sketch bake
          --stroke Stroke --armature Rig --chain DEF-spine:DEF-spine.003 --scene-range --timing arc
          --output ${_rigify}/baked.blend
  COMMAND ${STS_PACKAGING_BLENDER} -b --factory-startup --python-exit-code 1 ${_rigify}/baked.blend
          -P ${CMAKE_CURRENT_SOURCE_DIR}/demo/render_png.py -- ${_demo}/rigify.png 24 --highlight 49
          --label "a generated Rigify Basic Human, its spine's controls baked from one stroke" --label-at bottom
  DEPENDS ${STS_ZIP} ${CMAKE_CURRENT_SOURCE_DIR}/demo/rigify_scene.py ${CMAKE_CURRENT_SOURCE_DIR}/demo/make_scene.py
          ${CMAKE_CURRENT_SOURCE_DIR}/demo/render_png.py ${CMAKE_CURRENT_SOURCE_DIR}/data/strokes/arc_steady.json
  COMMENT "Demo: bake a generated Rigify spine along the example arc headless, render build/demo/rigify.png"
  VERBATIM)
add_custom_target(demo-rigify DEPENDS ${_demo}/rigify.png)
add_dependencies(demo-rigify extension_zip)

# The dragon picture (issue 13, point 8): Rigify's Bird metarig flying along one stroke with a wave,
# a twist and a looping, mirrored wing flap, all baked by the add-on in one bake (dragon_scene.py,
# the scene of test_dragon.py), rendered as onion skins with frame 25 in focus.
set(_dragon ${_demo}/dragon)
add_custom_command(OUTPUT ${_demo}/dragon.png
  COMMAND ${CMAKE_COMMAND} -E make_directory ${_dragon}
  COMMAND ${CMAKE_COMMAND} -DBLENDER=${STS_PACKAGING_BLENDER} -DUSER_RESOURCES=${_dragon}/user -DZIP=${STS_ZIP}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/tools/install_extension.cmake
  COMMAND ${CMAKE_COMMAND} -E env BLENDER_USER_RESOURCES=${_dragon}/user STS_SOURCE_DIR=${CMAKE_SOURCE_DIR}
          ${STS_PACKAGING_BLENDER} -b --python-exit-code 1 -P ${CMAKE_CURRENT_SOURCE_DIR}/demo/dragon_scene.py
          -- ${_dragon}/baked.blend
  COMMAND ${STS_PACKAGING_BLENDER} -b --factory-startup --python-exit-code 1 ${_dragon}/baked.blend
          -P ${CMAKE_CURRENT_SOURCE_DIR}/demo/render_png.py -- ${_demo}/dragon.png 6 --highlight 25
          --label "Rigify's Bird metarig: one flight stroke, a wave, a twist, a looping wing flap" --label-at bottom
  DEPENDS ${STS_ZIP} ${CMAKE_CURRENT_SOURCE_DIR}/demo/dragon_scene.py ${CMAKE_CURRENT_SOURCE_DIR}/demo/rigify_scene.py
          ${CMAKE_CURRENT_SOURCE_DIR}/demo/render_png.py ${CMAKE_CURRENT_SOURCE_DIR}/blender/test_dragon.py
  COMMENT "Demo: the dragon baked headless, render build/demo/dragon.png"
  VERBATIM)
add_custom_target(demo-dragon DEPENDS ${_demo}/dragon.png)
add_dependencies(demo-dragon extension_zip)

# The GUI picture (issue 14, point 8): Blender's window under Xvfb with a two-hop pen stroke baked,
# the overlay over the posed rig and the Space-Time panel (gui_scene.py; ImageMagick's import).
if(STS_BLENDER_GUI_5.2)
  add_custom_command(OUTPUT ${_demo}/gui.png
    COMMAND ${CMAKE_COMMAND} -E make_directory ${_demo}
    COMMAND ${CMAKE_COMMAND} -E env BLENDER_USER_RESOURCES=${CMAKE_BINARY_DIR}/blender-user/5.2
            STS_SOURCE_DIR=${CMAKE_SOURCE_DIR} ${STS_BLENDER_GUI_5.2} -P ${CMAKE_CURRENT_SOURCE_DIR}/demo/gui_scene.py
            -- ${_demo}/gui.png
    DEPENDS ${STS_ZIP} ${CMAKE_CURRENT_SOURCE_DIR}/demo/gui_scene.py
    COMMENT "Demo: the GUI with a baked stroke and the overlay, screenshot build/demo/gui.png"
    VERBATIM)
  add_custom_target(demo-gui DEPENDS ${_demo}/gui.png)
  add_dependencies(demo-gui extension_zip)
endif()
