amloc_add_module(NAME measures
  SOURCES recognition_model.cc point_quality.cc frustum_index.cc
          localization_quality.cc point_generation.cc
  PUBLIC_DEPS amloc::map
  PRIVATE_DEPS TBB::tbb nlohmann_json::nlohmann_json)
# The quality kernel takes square roots of sums of squares (never negative):
# without errno handling the compiler can vectorise them. Values unchanged.
# -Wno-psabi: GCC notes that the AVX2 clone's internal 32-byte vectors change
# the ABI of functions that pass them; none is exported (file-local helpers).
set_source_files_properties(localization_quality.cc PROPERTIES
  COMPILE_OPTIONS "-fno-math-errno;-Wno-psabi")
