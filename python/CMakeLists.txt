# Python bindings (issue 11): the `amloc` package, a thin Python layer
# (amloc/__init__.py) over the compiled extension `amloc._amloc` (pybind11).
#
# Build tree: ${CMAKE_BINARY_DIR}/python/amloc/ holds __init__.py and the
# extension, so `PYTHONPATH=<build>/python /usr/bin/python3 -c 'import amloc'`
# works without installing. Install: <prefix>/${AMLOC_PYTHON_INSTALL_DIR}/amloc.
# Only Debian's /usr/bin/python3 and pybind11-dev are used.

set(AMLOC_PYTHON_EXECUTABLE /usr/bin/python3 CACHE FILEPATH
    "Python interpreter the bindings are built for and tested with")
# The interpreter and its headers first (QUIET: a machine without
# python3-dev still configures, without the bindings), then pybind11, which
# reuses this Python (PYBIND11_FINDPYTHON).
set(Python_EXECUTABLE ${AMLOC_PYTHON_EXECUTABLE})
find_package(Python 3.7 COMPONENTS Interpreter Development.Module QUIET)
if(Python_FOUND)
  set(PYBIND11_FINDPYTHON ON)
  find_package(pybind11 2.6 CONFIG QUIET)
endif()
if(NOT Python_FOUND OR NOT pybind11_FOUND)
  message(STATUS "amloc: Python bindings not built: pybind11 or the Python headers are "
                 "missing (Debian: apt-get install pybind11-dev python3-dev)")
  return()
endif()

set(AMLOC_PYTHON_PACKAGE_DIR ${CMAKE_BINARY_DIR}/python/amloc)
# No LTO for the extension (pybind11's default): the work is in the static
# module libraries, which are not LTO objects; LTO only lengthened the link.
set(CMAKE_INTERPROCEDURAL_OPTIMIZATION OFF)

pybind11_add_module(amloc_python_ext MODULE
  src/module.cc
  src/bind_map.cc
  src/bind_measures.cc
  src/bind_criteria.cc
  src/bind_planning.cc
  src/bind_slam.cc)
set_target_properties(amloc_python_ext PROPERTIES
  OUTPUT_NAME _amloc
  LIBRARY_OUTPUT_DIRECTORY ${AMLOC_PYTHON_PACKAGE_DIR})
target_include_directories(amloc_python_ext PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
amloc_target_warnings(amloc_python_ext)
target_link_libraries(amloc_python_ext PRIVATE
  amloc::map amloc::measures amloc::criteria amloc::recognition amloc::occupancy
  amloc::planning amloc::slam)

# The pure-Python part of the package, copied next to the extension.
set(AMLOC_PYTHON_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/amloc/__init__.py)
set(AMLOC_PYTHON_COPIES)
foreach(src IN LISTS AMLOC_PYTHON_SOURCES)
  get_filename_component(name ${src} NAME)
  add_custom_command(OUTPUT ${AMLOC_PYTHON_PACKAGE_DIR}/${name}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${AMLOC_PYTHON_PACKAGE_DIR}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${src} ${AMLOC_PYTHON_PACKAGE_DIR}/${name}
    DEPENDS ${src}
    COMMENT "amloc python: ${name}")
  list(APPEND AMLOC_PYTHON_COPIES ${AMLOC_PYTHON_PACKAGE_DIR}/${name})
endforeach()
add_custom_target(amloc_python ALL DEPENDS ${AMLOC_PYTHON_COPIES} amloc_python_ext)

# Install next to Debian's other packages for this interpreter
# (<prefix>/lib/python3.X/dist-packages; /usr/local is on Debian's sys.path).
set(AMLOC_PYTHON_INSTALL_DIR
    "lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/dist-packages"
    CACHE STRING "Install directory of the amloc package, relative to the prefix")
install(TARGETS amloc_python_ext LIBRARY DESTINATION ${AMLOC_PYTHON_INSTALL_DIR}/amloc)
install(FILES ${AMLOC_PYTHON_SOURCES} DESTINATION ${AMLOC_PYTHON_INSTALL_DIR}/amloc)

# Tests: pytest on tests/python, and every notebook in notebooks-data/
# executed headless (fails on any cell error).
if(AMLOC_BUILD_TESTS)
  set(AMLOC_PYTHON_TEST_ENV
      "PYTHONPATH=${CMAKE_BINARY_DIR}/python"
      "AMLOC_BINARY=$<TARGET_FILE:amloc>"
      "AMLOC_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
      "AMLOC_NO_PROGRESS=1"
      "PYTHONDONTWRITEBYTECODE=1"
      "OMP_NUM_THREADS=1")
  add_test(NAME python.pytest
    COMMAND ${AMLOC_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider
            ${PROJECT_SOURCE_DIR}/tests/python
    WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
  set_tests_properties(python.pytest PROPERTIES
                       ENVIRONMENT "${AMLOC_PYTHON_TEST_ENV};MPLBACKEND=Agg" TIMEOUT 600)
  file(GLOB AMLOC_NOTEBOOKS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/notebooks-data/*.ipynb)
  foreach(nb IN LISTS AMLOC_NOTEBOOKS)
    get_filename_component(nb_name ${nb} NAME_WE)
    add_test(NAME python.notebook.${nb_name}
      COMMAND ${AMLOC_PYTHON_EXECUTABLE} -m nbconvert --to notebook --execute
              --ExecutePreprocessor.timeout=600 --ExecutePreprocessor.kernel_name=python3
              --output-dir ${CMAKE_BINARY_DIR}/python/notebooks-executed ${nb}
      WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
    set_tests_properties(python.notebook.${nb_name} PROPERTIES
                         ENVIRONMENT "${AMLOC_PYTHON_TEST_ENV}" TIMEOUT 900)
  endforeach()
endif()
