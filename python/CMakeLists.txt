# The Python module `isospline` (issue 16): pybind11 bindings over the library's public headers,
# built into build/python (import with PYTHONPATH=build/python) and installed into Debian's
# python3 dist-packages by `cmake --install`.
#
# On by default when Debian's Python 3 (headers included) and pybind11 are found. Off in the
# sanitizer build: an ASan-instrumented extension loaded into the (uninstrumented) python3 needs
# LD_PRELOAD of libasan to run at all, so the sanitizer build does not build or test it.

# The python3 first on PATH may be another interpreter without Debian's numpy/scipy: prefer
# Debian's own unless the caller chose one.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python interpreter of the isospline module")
endif()
find_package(Python3 COMPONENTS Interpreter Development QUIET)
find_package(pybind11 CONFIG QUIET)

set(isospline_python_default OFF)
if(Python3_FOUND AND pybind11_FOUND AND NOT ISOSPLINE_SANITIZE)
  set(isospline_python_default ON)
endif()
option(ISOSPLINE_PYTHON "Build the Python module (needs python3-dev and pybind11-dev)" ${isospline_python_default})

if(ISOSPLINE_PYTHON AND ISOSPLINE_SANITIZE)
  message(STATUS "isospline: ISOSPLINE_PYTHON is off in the sanitizer build "
                 "(an ASan extension needs libasan preloaded into python3)")
  return()
endif()
if(NOT ISOSPLINE_PYTHON)
  return()
endif()
if(NOT Python3_FOUND OR NOT pybind11_FOUND)
  message(FATAL_ERROR "ISOSPLINE_PYTHON=ON needs Python 3 development files and pybind11 "
                      "(scripts/setup.sh installs python3-dev and pybind11-dev)")
endif()

# The static libraries end up inside a shared object.
set_target_properties(isospline_core isospline_mesh isospline_compare isospline_itk PROPERTIES POSITION_INDEPENDENT_CODE ON)

file(GLOB ISOSPLINE_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
# NO_EXTRAS: no LTO or strip step (the link stays incremental and quick).
pybind11_add_module(isospline_python MODULE NO_EXTRAS ${ISOSPLINE_PYTHON_SOURCES})
set_target_properties(isospline_python PROPERTIES
  OUTPUT_NAME isospline
  LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
target_compile_definitions(isospline_python PRIVATE ISOSPLINE_VERSION="${PROJECT_VERSION}")
target_link_libraries(isospline_python PRIVATE isospline_core isospline_mesh isospline_compare isospline_itk isospline_warnings
  embree TBB::tbb)
# The type stubs beside the module, so editors and type checkers find them from build/python too.
add_custom_command(OUTPUT ${PROJECT_BINARY_DIR}/python/isospline.pyi
  COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/isospline.pyi ${PROJECT_BINARY_DIR}/python/isospline.pyi
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/isospline.pyi)
add_custom_target(isospline_python_stubs ALL DEPENDS ${PROJECT_BINARY_DIR}/python/isospline.pyi)

# Where Debian's python3 looks: /usr/lib/python3/dist-packages for the system prefix,
# <prefix>/lib/python3.X/dist-packages otherwise (/usr/local by default).
if(CMAKE_INSTALL_PREFIX STREQUAL "/usr")
  set(isospline_python_site lib/python3/dist-packages)
else()
  set(isospline_python_site lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/dist-packages)
endif()
set(ISOSPLINE_PYTHON_INSTALL_DIR ${isospline_python_site} CACHE STRING
    "Install folder of the Python module, relative to CMAKE_INSTALL_PREFIX")
install(TARGETS isospline_python LIBRARY DESTINATION ${ISOSPLINE_PYTHON_INSTALL_DIR})
install(FILES isospline.pyi DESTINATION ${ISOSPLINE_PYTHON_INSTALL_DIR})

if(BUILD_TESTING)
  add_test(NAME python
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -rs -p no:cacheprovider ${PROJECT_SOURCE_DIR}/tests/python
           WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
  set_tests_properties(python PROPERTIES
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;ISOSPLINE_EXE=$<TARGET_FILE:isospline>;ISOSPLINE_SOURCE_DIR=${PROJECT_SOURCE_DIR};ISOSPLINE_SHARED_DATA=${PROJECT_SOURCE_DIR}/../shared/data"
    TIMEOUT 300
    # Its renders use both cores, and the GIL test times two concurrent renders: nothing beside it.
    PROCESSORS 2)
endif()
