amloc_add_module(NAME ba
  SOURCES bundle_adjustment.cc gauge_manifold.cc reprojection.cc motion_only.cc
  PUBLIC_DEPS amloc::map Ceres::ceres)
