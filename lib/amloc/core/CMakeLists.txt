amloc_add_module(NAME core
  SOURCES error.cc progress.cc atomic_file.cc parse.cc logging.cc
  PUBLIC_DEPS Eigen3::Eigen glog::glog)
