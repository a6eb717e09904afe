# Viewer (self-contained three.js HTML) and top-view figures (OpenCV PNG).
# three.js and its OrbitControls come from Debian's libjs-three and are read
# at run time (ViewerOptions), never vendored.
amloc_add_module(NAME viz
  SOURCES colormap.cc scene.cc inputs.cc viewer.cc figure.cc
  PUBLIC_DEPS amloc::map amloc::occupancy
  PRIVATE_DEPS amloc::planning amloc::slam amloc::opencv amloc::octomap
               nlohmann_json::nlohmann_json)
