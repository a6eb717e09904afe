amloc_add_module(NAME map
  SOURCES map.cc pose_io.cc synthetic.cc
  PUBLIC_DEPS amloc::geometry)
