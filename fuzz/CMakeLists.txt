# libFuzzer harnesses for the map readers (docs/snapshot-format.md, "Fuzzing").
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

foreach(harness native colmap_text colmap_bin bal)
  add_executable(fuzz_${harness} fuzz_${harness}.cc)
  target_link_libraries(fuzz_${harness} PRIVATE amloc_fuzz_support)
  target_compile_options(fuzz_${harness} PRIVATE
    -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
  target_link_options(fuzz_${harness} PRIVATE -fsanitize=fuzzer,address,undefined)
endforeach()

# Writes the seed corpora (small synthetic maps in every format).
add_executable(fuzz_seeds fuzz_seeds.cc)
target_link_libraries(fuzz_seeds PRIVATE amloc::map)
