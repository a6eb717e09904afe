# Benchmarks: benchmarks/bench_<name>.cc, each its own executable in
# build/bin/, linked to every module and Google Benchmark. They report
# numbers; they are not tests.
file(GLOB AMLOC_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cc)
foreach(src IN LISTS AMLOC_BENCH_SOURCES)
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE amloc::all benchmark::benchmark TBB::tbb
                        nlohmann_json::nlohmann_json)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/lib)
  target_compile_definitions(${name} PRIVATE AMLOC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  amloc_target_warnings(${name})
endforeach()
