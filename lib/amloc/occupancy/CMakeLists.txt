amloc_add_module(NAME occupancy
  SOURCES gravity_frame.cc occupancy_map.cc view_carving.cc
  PUBLIC_DEPS amloc::map
  PRIVATE_DEPS amloc::octomap amloc::opencv)
