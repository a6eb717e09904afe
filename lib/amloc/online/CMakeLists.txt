# The online flight mode: the DroneLink interface, the simulated link, the
# real links (Tello, MAVLink), the flight loop. Sources are globbed so the
# flight loop and the links can grow side by side.
file(GLOB AMLOC_ONLINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
amloc_add_module(NAME online
  SOURCES ${AMLOC_ONLINE_SOURCES}
  PUBLIC_DEPS amloc::sim amloc::slam amloc::ba amloc::planning amloc::occupancy amloc::criteria
              amloc::measures amloc::map amloc::opencv
  PRIVATE_DEPS TBB::tbb yaml-cpp nlohmann_json::nlohmann_json Threads::Threads)
