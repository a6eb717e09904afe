# Every dependency comes from a Debian 12 package (see scripts/setup.sh).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(glog REQUIRED)
find_package(Ceres 2.1 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(TBB REQUIRED)
find_package(Threads REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d videoio)

# NLopt installs two configs under the same package name (C and C++ API);
# pick the C one explicitly and expose it as amloc::nlopt.
find_package(NLopt REQUIRED CONFIG PATHS /usr/lib/x86_64-linux-gnu/cmake/nlopt NO_DEFAULT_PATH)
if(NOT TARGET amloc::nlopt)
  add_library(amloc::nlopt INTERFACE IMPORTED)
  target_link_libraries(amloc::nlopt INTERFACE NLopt::nlopt)
endif()

# OctoMap exports un-namespaced targets: wrap them as amloc::octomap.
find_package(octomap REQUIRED)
if(NOT TARGET amloc::octomap)
  add_library(amloc::octomap INTERFACE IMPORTED)
  target_include_directories(amloc::octomap INTERFACE ${OCTOMAP_INCLUDE_DIRS})
  target_link_libraries(amloc::octomap INTERFACE ${OCTOMAP_LIBRARIES})
endif()

# OpenCV as one interface target.
if(NOT TARGET amloc::opencv)
  add_library(amloc::opencv INTERFACE IMPORTED)
  target_include_directories(amloc::opencv INTERFACE ${OpenCV_INCLUDE_DIRS})
  target_link_libraries(amloc::opencv INTERFACE ${OpenCV_LIBS})
endif()

if(AMLOC_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(AMLOC_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()
