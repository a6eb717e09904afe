amloc_add_module(NAME map
  SOURCES map.cc pose_io.cc synthetic.cc map_stats.cc map_io.cc native_io.cc colmap_io.cc bal_io.cc
  PUBLIC_DEPS amloc::geometry)
