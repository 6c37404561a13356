# Included by the top-level CMakeLists.txt before project() (which needs make and g++ already): on a Debian host, the packages
# the build needs (tests/tools/host-deps.sh) are checked, and installed when missing and the
# configure runs as root; otherwise the configure stops with one line naming them and the command
# that installs them. So `cmake --workflow --preset test` on a fresh Debian 12 machine needs nothing
# installed by hand. -DSTS_HOST_DEPS=OFF skips it (a pipeline that provides the packages itself).
option(STS_HOST_DEPS "Check (and as root install) the Debian packages the build needs" ON)
# The package list is Debian 12's (bookworm); another system (the Debian roots the toolchain tests
# build in have theirs provisioned) is left as it is.
if(NOT STS_HOST_DEPS OR NOT EXISTS /etc/os-release OR NOT EXISTS /usr/bin/dpkg-query)
  return()
endif()
file(STRINGS /etc/os-release _sts_codename REGEX "^VERSION_CODENAME=")
if(NOT _sts_codename STREQUAL "VERSION_CODENAME=bookworm")
  return()
endif()
set(_sts_deps_script ${CMAKE_CURRENT_LIST_DIR}/host-deps.sh)
set(_sts_deps_args)
set(_sts_deps_words "")
if(NOT STS_BUILD_PYTHON AND NOT STS_BLENDER)
  set(_sts_deps_args --core)
  set(_sts_deps_words " --core")
endif()
execute_process(COMMAND bash ${_sts_deps_script} --missing ${_sts_deps_args}
                OUTPUT_VARIABLE _sts_missing OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _sts_result)
if(NOT _sts_result EQUAL 0)
  message(FATAL_ERROR "tests/tools/host-deps.sh --missing failed (exit ${_sts_result})")
endif()
if(_sts_missing STREQUAL "")
  return()
endif()
execute_process(COMMAND id -u OUTPUT_VARIABLE _sts_uid OUTPUT_STRIP_TRAILING_WHITESPACE)
if(NOT _sts_uid STREQUAL "0")
  message(FATAL_ERROR "missing Debian packages: ${_sts_missing}; install them as root with "
                      "`sudo bash tests/tools/host-deps.sh${_sts_deps_words}` (from Debian's archive), then configure again")
endif()
message(STATUS "Installing the missing Debian packages: ${_sts_missing}")
execute_process(COMMAND bash ${_sts_deps_script} ${_sts_deps_args} RESULT_VARIABLE _sts_result)
if(NOT _sts_result EQUAL 0)
  message(FATAL_ERROR "installing the missing Debian packages (${_sts_missing}) failed: see above")
endif()
