# One binary, `amloc <command>`. Each command lives in cmd_<name>.cc and
# registers itself (see command.h), so adding a command needs no edit here.
file(GLOB AMLOC_CMD_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cc)
add_executable(amloc main.cc command.cc cli_util.cc ${AMLOC_CMD_SOURCES})
target_link_libraries(amloc PRIVATE amloc::all CLI11::CLI11 nlohmann_json::nlohmann_json TBB::tbb)
target_include_directories(amloc PRIVATE ${PROJECT_SOURCE_DIR}/lib ${CMAKE_CURRENT_SOURCE_DIR})
amloc_target_warnings(amloc)
