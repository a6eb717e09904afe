# amloc_viz_tests: the viz module (colour maps, scene data, the page's
# embedded JSON, the figure's pixels, the page rendered in headless Chromium)
# and the two commands end to end (so the CLI binary is a dependency).
file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
add_executable(amloc_viz_tests ${sources})
target_link_libraries(amloc_viz_tests PRIVATE amloc::viz amloc_test_common
                      nlohmann_json::nlohmann_json)
add_dependencies(amloc_viz_tests amloc)
amloc_target_warnings(amloc_viz_tests)
gtest_discover_tests(amloc_viz_tests DISCOVERY_TIMEOUT 60
  PROPERTIES ENVIRONMENT "AMLOC_NO_PROGRESS=1")
