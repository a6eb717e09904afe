# The sim tests also use OpenCV directly (FAST/ORB repeatability on rendered
# frames), so this folder takes over from the generic rule in tests/.
file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
add_executable(amloc_sim_tests ${sources})
target_link_libraries(amloc_sim_tests PRIVATE amloc::sim amloc::opencv amloc_test_common)
amloc_target_warnings(amloc_sim_tests)
gtest_discover_tests(amloc_sim_tests DISCOVERY_TIMEOUT 60
  PROPERTIES ENVIRONMENT "AMLOC_NO_PROGRESS=1")
