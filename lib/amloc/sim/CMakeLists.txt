amloc_add_module(NAME sim
  SOURCES world.cc texture.cc render.cc features.cc vehicle.cc faults.cc drone.cc
  PUBLIC_DEPS amloc::map
  PRIVATE_DEPS amloc::measures amloc::opencv yaml-cpp TBB::tbb)
# Built-in worlds live in the source tree (override with $AMLOC_WORLDS).
target_compile_definitions(amloc_sim PRIVATE
  AMLOC_WORLDS_DIR="${PROJECT_SOURCE_DIR}/datasets/worlds")
