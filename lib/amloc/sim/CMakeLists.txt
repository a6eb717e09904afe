amloc_add_module(NAME sim
  SOURCES world.cc texture.cc render.cc features.cc vehicle.cc faults.cc drone.cc navdata.cc
  PUBLIC_DEPS amloc::map
  PRIVATE_DEPS amloc::measures amloc::opencv yaml-cpp TBB::tbb)
# Built-in worlds live in the source tree (override with $AMLOC_WORLDS).
target_compile_definitions(amloc_sim PRIVATE
  AMLOC_WORLDS_DIR="${PROJECT_SOURCE_DIR}/datasets/worlds")
# -Wno-psabi: GCC notes that the 32-byte vector types of the renderer's row
# kernels change the ABI of the functions that pass them; none is exported
# (file-local helpers, always inlined).
set_source_files_properties(render.cc PROPERTIES COMPILE_OPTIONS "-Wno-psabi")
