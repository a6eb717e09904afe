amloc_add_module(NAME ba
  SOURCES bundle_adjustment.cc gauge_manifold.cc reprojection.cc
  PUBLIC_DEPS amloc::map Ceres::ceres)
