# Test layout: tests/<module>/*_test.cc, one gtest executable per module
# (amloc_<module>_tests), linked to amloc::<module> and the common test main.
# A module folder with its own CMakeLists.txt takes over instead.
# tests/integration/ runs the CLI end to end (it gets AMLOC_BINARY).
include(GoogleTest)

add_library(amloc_test_common STATIC common/test_main.cc common/test_util.cc)
target_include_directories(amloc_test_common PUBLIC ${PROJECT_SOURCE_DIR}/lib ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(amloc_test_common PUBLIC amloc::core GTest::gtest GTest::gmock)
target_compile_definitions(amloc_test_common PUBLIC
  AMLOC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  AMLOC_BINARY="$<TARGET_FILE:amloc>")
amloc_target_warnings(amloc_test_common)

function(amloc_add_test_dir dir link_target)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*_test.cc)
  if(NOT sources)
    return()
  endif()
  set(exe amloc_${dir}_tests)
  add_executable(${exe} ${sources})
  target_link_libraries(${exe} PRIVATE ${link_target} amloc_test_common)
  amloc_target_warnings(${exe})
  gtest_discover_tests(${exe} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "AMLOC_NO_PROGRESS=1")
endfunction()

foreach(module IN LISTS AMLOC_MODULES)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  elseif(TARGET amloc_${module} AND IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${module})
    amloc_add_test_dir(${module} amloc::${module})
  endif()
endforeach()

if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/integration)
  amloc_add_test_dir(integration amloc::all)
  if(TARGET amloc_integration_tests)
    add_dependencies(amloc_integration_tests amloc)
  endif()
endif()
