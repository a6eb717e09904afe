amloc_add_module(NAME planning
  SOURCES evaluator.cc candidates.cc planner.cc
  PUBLIC_DEPS amloc::measures amloc::occupancy
  PRIVATE_DEPS amloc::nlopt TBB::tbb)
