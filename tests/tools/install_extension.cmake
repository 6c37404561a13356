# cmake -DBLENDER=launcher -DUSER_RESOURCES=dir -DZIP=file.zip -P install_extension.cmake
# Installs and enables the extension zip in a fresh, throwaway BLENDER_USER_RESOURCES, as a user
# would (Preferences > Get Extensions > Install from Disk does the same).
file(REMOVE_RECURSE ${USER_RESOURCES})
file(MAKE_DIRECTORY ${USER_RESOURCES})
execute_process(
  COMMAND ${CMAKE_COMMAND} -E env BLENDER_USER_RESOURCES=${USER_RESOURCES}
          ${BLENDER} -b --command extension install-file -r user_default -e ${ZIP}
  RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "installing ${ZIP} into ${USER_RESOURCES} failed (exit ${rc})")
endif()
file(GLOB_RECURSE installed ${USER_RESOURCES}/extensions/user_default/spacetime_sketch/__init__.py)
if(NOT installed)
  message(FATAL_ERROR "the extension is not in ${USER_RESOURCES}/extensions/user_default after install")
endif()
