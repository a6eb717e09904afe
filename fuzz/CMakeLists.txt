# libFuzzer harnesses for the map readers (docs/snapshot-format.md, "Fuzzing")
# and for the flight's inputs: world files, pose/goal files, the MAVLink and
# Tello link protocols (docs/online.md, "Fuzzing the flight's inputs").
# Configure with -DAMLOC_FUZZ=ON -DCMAKE_CXX_COMPILER=clang++ (scripts/fuzz.sh
# does this in build-fuzz/). The readers are compiled a second time here, into
# amloc_fuzz_support, with coverage instrumentation and ASan+UBSan, so the
# normal targets of the tree stay uninstrumented.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "AMLOC_FUZZ=ON needs clang++ (-DCMAKE_CXX_COMPILER=clang++)")
endif()

set(AMLOC_FUZZ_FLAGS -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                     -fno-omit-frame-pointer -g)
set(fuzz_sources "")
foreach(module core geometry map)
  get_target_property(srcs amloc_${module} SOURCES)
  get_target_property(dir amloc_${module} SOURCE_DIR)
  foreach(s IN LISTS srcs)
    list(APPEND fuzz_sources ${dir}/${s})
  endforeach()
endforeach()
add_library(amloc_fuzz_support STATIC ${fuzz_sources})
target_include_directories(amloc_fuzz_support PUBLIC ${PROJECT_SOURCE_DIR}/lib)
target_link_libraries(amloc_fuzz_support PUBLIC Eigen3::Eigen glog::glog)
target_compile_options(amloc_fuzz_support PRIVATE ${AMLOC_FUZZ_FLAGS})

# The flight's readers: the world YAML (sim), the OctoMap reader (occupancy),
# the MAVLink codec and the Tello text protocol (online), compiled the same
# way (liboctomap itself is Debian's, not instrumented).
set(flight_sources
  ${PROJECT_SOURCE_DIR}/lib/amloc/occupancy/occupancy_map.cc
  ${PROJECT_SOURCE_DIR}/lib/amloc/occupancy/gravity_frame.cc
  ${PROJECT_SOURCE_DIR}/lib/amloc/sim/world.cc
  ${PROJECT_SOURCE_DIR}/lib/amloc/sim/texture.cc
  ${PROJECT_SOURCE_DIR}/lib/amloc/online/mavlink_codec.cc
  ${PROJECT_SOURCE_DIR}/lib/amloc/online/tello_protocol.cc
  ${PROJECT_SOURCE_DIR}/lib/amloc/online/drone_link.cc)
add_library(amloc_fuzz_flight STATIC ${flight_sources})
target_link_libraries(amloc_fuzz_flight PUBLIC amloc_fuzz_support amloc::opencv amloc::octomap
                                               yaml-cpp)
target_compile_definitions(amloc_fuzz_flight PRIVATE
  AMLOC_WORLDS_DIR="${PROJECT_SOURCE_DIR}/datasets/worlds")
target_compile_options(amloc_fuzz_flight PRIVATE ${AMLOC_FUZZ_FLAGS})

foreach(harness native colmap_text colmap_bin bal poses world octomap mavlink tello)
  add_executable(fuzz_${harness} fuzz_${harness}.cc)
  target_link_libraries(fuzz_${harness} PRIVATE amloc_fuzz_flight)
  target_compile_options(fuzz_${harness} PRIVATE
    -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
  target_link_options(fuzz_${harness} PRIVATE -fsanitize=fuzzer,address,undefined)
endforeach()

# Writes the seed corpora (small synthetic maps in every format).
add_executable(fuzz_seeds fuzz_seeds.cc ${PROJECT_SOURCE_DIR}/lib/amloc/online/mavlink_codec.cc)
target_link_libraries(fuzz_seeds PRIVATE amloc::map amloc::occupancy)
