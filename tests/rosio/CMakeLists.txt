# amloc_rosio_tests: only when the rosio module was built (ROS 1 found). The
# tests write bags with the rosbag API directly too, so they see the ROS
# headers (amloc_ros1), and run `amloc rosbag` end to end.
if(NOT TARGET amloc_rosio)
  return()
endif()
file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
add_executable(amloc_rosio_tests ${sources})
target_link_libraries(amloc_rosio_tests PRIVATE amloc::rosio amloc::slam amloc_ros1
                      amloc_test_common nlohmann_json::nlohmann_json)
add_dependencies(amloc_rosio_tests amloc)
amloc_target_warnings(amloc_rosio_tests)
gtest_discover_tests(amloc_rosio_tests DISCOVERY_TIMEOUT 60
  PROPERTIES ENVIRONMENT "AMLOC_NO_PROGRESS=1")
