amloc_add_module(NAME recognition
  SOURCES image.cc homography.cc planar_target.cc pipeline.cc measurement.cc model.cc fit.cc
  PUBLIC_DEPS amloc::core amloc::geometry amloc::measures
  PRIVATE_DEPS amloc::opencv Ceres::ceres nlohmann_json::nlohmann_json)
