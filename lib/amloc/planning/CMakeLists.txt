amloc_add_module(NAME planning
  SOURCES evaluator.cc candidates.cc quality_source.cc planner.cc
  PUBLIC_DEPS amloc::measures amloc::criteria amloc::occupancy
  PRIVATE_DEPS amloc::nlopt TBB::tbb)
