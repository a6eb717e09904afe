amloc_add_module(NAME slam
  SOURCES sequence.cc features.cc two_view.cc bundle.cc slam_system.cc
          snapshot_writer.cc evaluation.cc synthetic_video.cc quality_trace.cc
  PUBLIC_DEPS amloc::map amloc::measures amloc::ba amloc::opencv
  PRIVATE_DEPS Ceres::ceres TBB::tbb yaml-cpp nlohmann_json::nlohmann_json)
