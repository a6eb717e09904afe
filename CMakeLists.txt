cmake_minimum_required(VERSION 3.22)
project(amloc VERSION 0.1.0 LANGUAGES CXX)

# Build type defaults to Release; the sanitizer preset overrides it.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

option(AMLOC_BUILD_TESTS "Build the gtest suite" ON)
option(AMLOC_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(AMLOC_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(AMLOC_FUZZ "Build libFuzzer harnesses (needs clang)" OFF)
option(AMLOC_NATIVE "Compile with -march=native" OFF)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(AmlocCompilerFlags)
include(AmlocDependencies)
include(AmlocHelpers)

# Modules in layer order: a module may link only modules listed before it.
set(AMLOC_MODULES core geometry map measures ba criteria recognition occupancy
                  planning slam sim online viz)
foreach(module IN LISTS AMLOC_MODULES)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/lib/amloc/${module}/CMakeLists.txt)
    add_subdirectory(lib/amloc/${module})
  endif()
endforeach()

# amloc::all links every module that exists (tools, benchmarks, integration).
add_library(amloc_all INTERFACE)
add_library(amloc::all ALIAS amloc_all)
foreach(module IN LISTS AMLOC_MODULES)
  if(TARGET amloc_${module})
    target_link_libraries(amloc_all INTERFACE amloc_${module})
  endif()
endforeach()

add_subdirectory(tools)

if(AMLOC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(AMLOC_BUILD_BENCHMARKS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/benchmarks/CMakeLists.txt)
  add_subdirectory(benchmarks)
endif()
if(AMLOC_FUZZ)
  add_subdirectory(fuzz)
endif()
