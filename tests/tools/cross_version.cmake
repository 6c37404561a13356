# cmake -DFILE=... -DSOURCE=... -DRUN=run.py -DMAKE_BLENDER=... -DMAKE_TEST=... -DMAKE_USER=...
#       -DREAD_BLENDER=... -DREAD_TEST=... -DREAD_USER=... -P cross_version.cmake
# Runs the MAKE test file in one Blender (it saves FILE), then the READ test file in another (it
# opens FILE), each with its own installed extension; fails when either fails.
get_filename_component(dir ${FILE} DIRECTORY)
file(MAKE_DIRECTORY ${dir})
file(REMOVE ${FILE} ${FILE}.json)
foreach(step MAKE READ)
  execute_process(COMMAND ${CMAKE_COMMAND} -E env BLENDER_USER_RESOURCES=${${step}_USER} STS_SOURCE_DIR=${SOURCE}
                          STS_CROSS_FILE=${FILE} STS_TEST_TMP=${dir}
                          ${${step}_BLENDER} -b --python-exit-code 1 -P ${RUN} -- ${${step}_TEST}
                  RESULT_VARIABLE result)
  if(NOT result EQUAL 0)
    message(FATAL_ERROR "the ${step} step failed (exit ${result})")
  endif()
endforeach()
