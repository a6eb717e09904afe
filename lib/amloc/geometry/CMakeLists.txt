amloc_add_module(NAME geometry
  SOURCES camera.cc rigid3.cc triangulation.cc
  PUBLIC_DEPS amloc::core)
