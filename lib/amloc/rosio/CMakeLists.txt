# ROS 1 bags (optional): Debian 12's rosbag_storage and message headers,
# found with plain find_path / find_library. Their catkin-generated CMake
# configs are not used: rosbag_storage's pulls in pluginlib and ament (and a
# Python module), which a plain CMake project does not need.
# Packages: librosbag-storage-dev libsensor-msgs-dev libnav-msgs-dev
#           libgeometry-msgs-dev libstd-msgs-dev
option(AMLOC_WITH_ROS "Build the rosio module (ROS 1 bags) when Debian's ROS 1 packages are found" ON)
if(NOT AMLOC_WITH_ROS)
  message(STATUS "amloc: ROS 1 support off (AMLOC_WITH_ROS=OFF); the rosio module and "
                 "`amloc rosbag` are not built.")
  return()
endif()
find_path(AMLOC_ROSBAG_INCLUDE_DIR rosbag/bag.h)
find_path(AMLOC_ROS_SENSOR_MSGS_INCLUDE_DIR sensor_msgs/Image.h)
find_path(AMLOC_ROS_NAV_MSGS_INCLUDE_DIR nav_msgs/Path.h)
find_path(AMLOC_ROS_GEOMETRY_MSGS_INCLUDE_DIR geometry_msgs/PoseArray.h)
# rosbag/bag.h includes pluginlib (ROS 2 style include/<pkg>/<pkg>/ layout),
# which includes class_loader, rcutils, rcpputils and ament_index_cpp headers.
find_path(AMLOC_ROS_PLUGINLIB_INCLUDE_DIR pluginlib/class_loader.hpp PATH_SUFFIXES pluginlib)
find_path(AMLOC_ROS_CLASS_LOADER_INCLUDE_DIR class_loader/class_loader.hpp
          PATH_SUFFIXES class_loader)
find_path(AMLOC_ROS_RCUTILS_INCLUDE_DIR rcutils/types.h PATH_SUFFIXES rcutils)
find_path(AMLOC_ROS_RCPPUTILS_INCLUDE_DIR rcpputils/shared_library.hpp PATH_SUFFIXES rcpputils)
find_path(AMLOC_ROS_AMENT_INDEX_INCLUDE_DIR ament_index_cpp/get_package_prefix.hpp
          PATH_SUFFIXES ament_index_cpp)
find_library(AMLOC_ROSBAG_STORAGE_LIBRARY rosbag_storage)
find_library(AMLOC_ROSTIME_LIBRARY rostime)
find_library(AMLOC_ROSCPP_SERIALIZATION_LIBRARY roscpp_serialization)
find_library(AMLOC_ROS_CPP_COMMON_LIBRARY cpp_common)
find_library(AMLOC_CONSOLE_BRIDGE_LIBRARY console_bridge)
find_library(AMLOC_BOOST_FILESYSTEM_LIBRARY boost_filesystem)
set(AMLOC_ROS_INCLUDE_VARS AMLOC_ROSBAG_INCLUDE_DIR AMLOC_ROS_SENSOR_MSGS_INCLUDE_DIR
    AMLOC_ROS_NAV_MSGS_INCLUDE_DIR AMLOC_ROS_GEOMETRY_MSGS_INCLUDE_DIR
    AMLOC_ROS_PLUGINLIB_INCLUDE_DIR AMLOC_ROS_CLASS_LOADER_INCLUDE_DIR
    AMLOC_ROS_RCUTILS_INCLUDE_DIR AMLOC_ROS_RCPPUTILS_INCLUDE_DIR
    AMLOC_ROS_AMENT_INDEX_INCLUDE_DIR)
set(AMLOC_ROS_VARS ${AMLOC_ROS_INCLUDE_VARS}
    AMLOC_ROSBAG_STORAGE_LIBRARY AMLOC_ROSTIME_LIBRARY AMLOC_ROSCPP_SERIALIZATION_LIBRARY
    AMLOC_ROS_CPP_COMMON_LIBRARY AMLOC_CONSOLE_BRIDGE_LIBRARY AMLOC_BOOST_FILESYSTEM_LIBRARY)
set(AMLOC_ROS_MISSING "")
foreach(var IN LISTS AMLOC_ROS_VARS)
  if(NOT ${var})
    list(APPEND AMLOC_ROS_MISSING ${var})
  endif()
endforeach()
if(AMLOC_ROS_MISSING)
  message(STATUS "amloc: ROS 1 not found (${AMLOC_ROS_MISSING}); the rosio module and "
                 "`amloc rosbag` are not built. Install librosbag-storage-dev libsensor-msgs-dev "
                 "libnav-msgs-dev libgeometry-msgs-dev libstd-msgs-dev to enable them.")
  return()
endif()
message(STATUS "amloc: ROS 1 bags enabled (rosbag_storage ${AMLOC_ROSBAG_STORAGE_LIBRARY})")

add_library(amloc_ros1 INTERFACE)
foreach(var IN LISTS AMLOC_ROS_INCLUDE_VARS)
  target_include_directories(amloc_ros1 SYSTEM INTERFACE ${${var}})
endforeach()
target_link_libraries(amloc_ros1 INTERFACE ${AMLOC_ROSBAG_STORAGE_LIBRARY} ${AMLOC_ROSTIME_LIBRARY}
  ${AMLOC_ROSCPP_SERIALIZATION_LIBRARY} ${AMLOC_ROS_CPP_COMMON_LIBRARY}
  ${AMLOC_CONSOLE_BRIDGE_LIBRARY} ${AMLOC_BOOST_FILESYSTEM_LIBRARY})

amloc_add_module(NAME rosio
  SOURCES bag_io.cc export.cc
  PUBLIC_DEPS amloc::map amloc::opencv
  PRIVATE_DEPS amloc_ros1)
# `amloc rosbag` (tools/cmd_rosbag.cc) and tests/rosio test this.
target_compile_definitions(amloc_rosio PUBLIC AMLOC_HAVE_ROSIO=1)
