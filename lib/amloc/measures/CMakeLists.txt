amloc_add_module(NAME measures
  SOURCES recognition_model.cc point_quality.cc frustum_index.cc
          localization_quality.cc point_generation.cc
  PUBLIC_DEPS amloc::map
  PRIVATE_DEPS TBB::tbb nlohmann_json::nlohmann_json)
