// `amloc view`: one self-contained HTML page that shows a VizScene in 3D with
// three.js and its OrbitControls, both read at run time from Debian's
// libjs-three and inlined into the page (no network access when viewing).
//
// The page holds the scene as JSON in
//   <script id="amloc-scene" type="application/json"> ... </script>
// (SceneToJson, with every "</" written "<\/" so the JSON cannot end the
// script element), then three.js, OrbitControls and the viewer script. When
// the first frame has been drawn the script sets document.title to
// "amloc view: ready" (a hook for headless checks).
#pragma once

#include <string>

#include "amloc/viz/scene.h"

namespace amloc::viz {

struct ViewerOptions {
  std::string three_js = "/usr/share/javascript/three/three.min.js";
  std::string orbit_controls_js =
      "/usr/share/javascript/three/examples/js/controls/OrbitControls.js";
  // Map point size on screen (px).
  double point_size_px = 3.0;
  // Background colour (CSS).
  std::string background = "#ffffff";
};

// The page. Throws InputError naming the script path when a script cannot be
// read (libjs-three not installed).
std::string ViewerHtml(const VizScene& scene, const ViewerOptions& options = ViewerOptions());
// Writes ViewerHtml atomically.
void WriteViewerHtml(const std::string& path, const VizScene& scene,
                     const ViewerOptions& options = ViewerOptions());

// The scene JSON embedded in a page written by ViewerHtml (the "<\/" escapes
// undone by the JSON parser); throws InputError when the page has none.
std::string ExtractSceneJson(const std::string& html);

}  // namespace amloc::viz
