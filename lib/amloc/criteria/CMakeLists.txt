amloc_add_module(NAME criteria
  SOURCES fisher.cc motion_only.cc trials.cc evaluator.cc stats.cc ablation_config.cc ablation.cc
  PUBLIC_DEPS amloc::measures amloc::ba
  PRIVATE_DEPS Ceres::ceres amloc::opencv TBB::tbb yaml-cpp nlohmann_json::nlohmann_json)
