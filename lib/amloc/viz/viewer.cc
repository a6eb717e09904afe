#include "amloc/viz/viewer.h"

#include <cctype>
#include <fstream>
#include <sstream>

#include "amloc/core/atomic_file.h"
#include "amloc/core/error.h"

namespace amloc::viz {
namespace {

constexpr const char* kSceneOpen = "<script id=\"amloc-scene\" type=\"application/json\">";

std::string ReadScript(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw InputError(path, "", "", "cannot read (Debian package libjs-three not installed?)");
  }
  std::stringstream s;
  s << in.rdbuf();
  std::string text = s.str();
  std::string lower = text;
  for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (lower.find("</script") != std::string::npos) {
    throw InputError(path, "", "", "contains '</script' and cannot be inlined");
  }
  return text;
}

// "</" -> "<\/": valid JSON, and never closes the <script> element.
std::string EscapeForScript(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '<' && i + 1 < text.size() && text[i + 1] == '/') {
      out += "<\\/";
      ++i;
    } else {
      out += text[i];
    }
  }
  return out;
}

std::string HtmlEscape(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '&': out += "&amp;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

// The viewer script (three.js r111 API: BufferGeometry.setAttribute,
// THREE.VertexColors, InstancedMesh).
constexpr const char* kViewerJs = R"JS(
(function () {
  'use strict';
  var S = JSON.parse(document.getElementById('amloc-scene').textContent);
  var cfg = JSON.parse(document.getElementById('amloc-config').textContent);
  var container = document.getElementById('view');
  var renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setSize(window.innerWidth, window.innerHeight);
  renderer.setClearColor(new THREE.Color(cfg.background), 1);
  container.appendChild(renderer.domElement);
  var scene = new THREE.Scene();
  var up = new THREE.Vector3(S.up[0], S.up[1], S.up[2]).normalize();
  var camera = new THREE.PerspectiveCamera(50, window.innerWidth / window.innerHeight, 0.01, 1e5);
  camera.up.copy(up);
  scene.add(new THREE.AmbientLight(0xffffff, 0.6));
  var sun = new THREE.DirectionalLight(0xffffff, 0.6);
  sun.position.copy(up).multiplyScalar(10).add(new THREE.Vector3(3, 2, 0));
  scene.add(sun);
  var layers = {};
  var box = new THREE.Box3();

  function rgbToColour(c) { return new THREE.Color(c[0] / 255, c[1] / 255, c[2] / 255); }
  function poseCentre(p) { return new THREE.Vector3(p[0], p[1], p[2]); }
  function poseQuat(p) { return new THREE.Quaternion(p[4], p[5], p[6], p[3]); }
  function addLayer(name, obj) {
    if (!layers[name]) { layers[name] = new THREE.Group(); scene.add(layers[name]); }
    layers[name].add(obj);
  }

  // Map points, coloured.
  if (S.points.count > 0) {
    var g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.Float32BufferAttribute(S.points.xyz, 3));
    var cols = new Float32Array(S.points.rgb.length);
    for (var i = 0; i < cols.length; ++i) cols[i] = S.points.rgb[i] / 255;
    g.setAttribute('color', new THREE.BufferAttribute(cols, 3));
    g.computeBoundingBox();
    box.union(g.boundingBox);
    var m = new THREE.PointsMaterial({ size: cfg.point_size_px, sizeAttenuation: false,
                                       vertexColors: THREE.VertexColors });
    addLayer('points', new THREE.Points(g, m));
  }

  // Keyframe frustums: centre to the four corners, and the image rectangle.
  if (S.keyframes.length > 0) {
    var fp = [];
    S.keyframes.forEach(function (k) {
      var f = k.frustum;
      for (var c = 1; c <= 4; ++c) { fp.push.apply(fp, f[0]); fp.push.apply(fp, f[c]); }
      for (var c2 = 1; c2 <= 4; ++c2) { fp.push.apply(fp, f[c2]); fp.push.apply(fp, f[c2 % 4 + 1]); }
      box.expandByPoint(poseCentre(f[0]));
    });
    var fg = new THREE.BufferGeometry();
    fg.setAttribute('position', new THREE.Float32BufferAttribute(fp, 3));
    addLayer('keyframes', new THREE.LineSegments(fg,
        new THREE.LineBasicMaterial({ color: 0x1f4fff })));
  }

  // A pose: a small sphere at the centre and a stick along the viewing direction.
  var depth = S.frustum_depth > 0 ? S.frustum_depth : 0.1;
  var sphere = new THREE.SphereBufferGeometry(depth * 0.15, 10, 8);
  function addPose(layer, p, colour, scale) {
    var c = poseCentre(p);
    var mesh = new THREE.Mesh(sphere, new THREE.MeshBasicMaterial({ color: colour }));
    mesh.position.copy(c);
    mesh.scale.setScalar(scale || 1);
    addLayer(layer, mesh);
    var dir = new THREE.Vector3(0, 0, 1).applyQuaternion(poseQuat(p)).multiplyScalar(depth * 1.5);
    var lg = new THREE.BufferGeometry().setFromPoints([c, c.clone().add(dir)]);
    addLayer(layer, new THREE.Line(lg, new THREE.LineBasicMaterial({ color: colour })));
    box.expandByPoint(c);
  }
  // Lowest score first: where poses share a position (several yaws), three.js's
  // depth test (LessEqual) lets the last drawn sphere win, so the best one shows
  // (as in the figure).
  function byScoreAsc(list) {
    var name = S.score.name;
    function v(p) {
      var x = name && p.scores[name];
      return (typeof x === 'number') ? x : -Infinity;
    }
    return list.slice().sort(function (a, b) { return v(a) - v(b); });
  }
  byScoreAsc(S.poses).forEach(function (p) { addPose('poses', p.pose, rgbToColour(p.colour)); });

  // The plan: top candidates, the chosen pose, the straight path from the start.
  if (S.plan) {
    byScoreAsc(S.plan.top).forEach(function (p) {
      addPose('plan', p.pose, rgbToColour(p.colour), 0.8);
    });
    addPose('plan', S.plan.pose, new THREE.Color(0xd000d0), 1.6);
    if (S.plan.start) {
      addPose('plan', S.plan.start, new THREE.Color(0x000000), 1.2);
      var pg = new THREE.BufferGeometry().setFromPoints(
          [poseCentre(S.plan.start), poseCentre(S.plan.pose)]);
      addLayer('plan', new THREE.Line(pg, new THREE.LineBasicMaterial({ color: 0xd000d0 })));
    }
    if (S.plan.goal) addPose('plan', S.plan.goal, new THREE.Color(0x00a0a0), 1.6);
  }

  // Trajectory.
  if (S.trajectory.length > 1) {
    var tp = S.trajectory.map(function (c) { return new THREE.Vector3(c[0], c[1], c[2]); });
    tp.forEach(function (v) { box.expandByPoint(v); });
    var tg = new THREE.BufferGeometry().setFromPoints(tp);
    addLayer('trajectory', new THREE.Line(tg, new THREE.LineBasicMaterial({ color: 0xff8000 })));
  }

  // Occupied OctoMap cells: one instanced, translucent box per cell.
  if (S.octomap.count > 0) {
    var r = S.octomap.resolution;
    var cube = new THREE.BoxBufferGeometry(r, r, r);
    var cm = new THREE.MeshLambertMaterial({ color: 0x8a8a8a, transparent: true, opacity: 0.35,
                                             depthWrite: false });
    var inst = new THREE.InstancedMesh(cube, cm, S.octomap.count);
    var mat = new THREE.Matrix4();
    var cc = S.octomap.centres;
    for (var ci = 0; ci < S.octomap.count; ++ci) {
      var k = S.octomap.sizes[ci] / r;  // pruned leaves are larger
      mat.makeScale(k, k, k);
      mat.setPosition(cc[3 * ci], cc[3 * ci + 1], cc[3 * ci + 2]);
      inst.setMatrixAt(ci, mat);
    }
    inst.instanceMatrix.needsUpdate = true;
    addLayer('octomap', inst);
  }

  // Camera: look at the scene from above and behind, along the up direction.
  if (box.isEmpty()) box.setFromCenterAndSize(new THREE.Vector3(), new THREE.Vector3(1, 1, 1));
  var centre = box.getCenter(new THREE.Vector3());
  var size = box.getSize(new THREE.Vector3()).length();
  var side = new THREE.Vector3(1, 0, 0);
  if (Math.abs(side.dot(up)) > 0.9) side.set(0, 1, 0);
  side.addScaledVector(up, -side.dot(up)).normalize();
  camera.position.copy(centre).addScaledVector(side, -0.9 * size).addScaledVector(up, 0.7 * size);
  camera.near = size / 1000;
  camera.far = size * 100;
  camera.updateProjectionMatrix();
  var controls = new THREE.OrbitControls(camera, renderer.domElement);
  controls.target.copy(centre);
  controls.update();

  // Panel: counts, legend with layer toggles, colour bar.
  var info = document.getElementById('info');
  var rows = [
    ['points', 'map points', S.points.count, null],
    ['keyframes', 'keyframe frustums', S.keyframes.length, '#1f4fff'],
    ['poses', 'candidate poses', S.poses.length, null],
    ['plan', 'plan' + (S.plan && S.plan.mode ? ' (' + S.plan.mode + ')' : '') +
     ': chosen pose, path from the start, top candidates', S.plan ? S.plan.top.length : 0,
     '#d000d0'],
    ['trajectory', 'trajectory', S.trajectory.length, '#ff8000'],
    ['octomap', 'occupied cells (' + S.octomap.resolution + ' m)', S.octomap.count, '#8a8a8a']];
  rows.forEach(function (row) {
    if (!layers[row[0]]) return;
    var d = document.createElement('label');
    var cb = document.createElement('input');
    cb.type = 'checkbox'; cb.checked = true;
    cb.onchange = function () { layers[row[0]].visible = cb.checked; };
    d.appendChild(cb);
    if (row[3]) {
      var sw = document.createElement('span');
      sw.className = 'swatch'; sw.style.background = row[3];
      d.appendChild(sw);
    }
    d.appendChild(document.createTextNode(' ' + row[1] + ': ' + row[2]));
    info.appendChild(d);
  });
  if (S.score.name && (S.poses.length > 0 || (S.plan && S.plan.top.length > 0))) {
    var stops = S.score.bar.map(function (c, i) {
      return 'rgb(' + c.join(',') + ') ' + (100 * i / (S.score.bar.length - 1)) + '%';
    });
    var bar = document.createElement('div');
    bar.className = 'bar';
    bar.style.background = 'linear-gradient(to right, ' + stops.join(', ') + ')';
    var lab = document.createElement('div');
    lab.className = 'barlabel';
    lab.innerHTML = '<span>' + S.score.min.toPrecision(3) + '</span><b>' + S.score.name +
                    '</b><span>' + S.score.max.toPrecision(3) + '</span>';
    info.appendChild(bar);
    info.appendChild(lab);
  }

  function onResize() {
    camera.aspect = window.innerWidth / window.innerHeight;
    camera.updateProjectionMatrix();
    renderer.setSize(window.innerWidth, window.innerHeight);
  }
  window.addEventListener('resize', onResize);
  var first = true;
  function animate() {
    requestAnimationFrame(animate);
    controls.update();
    renderer.render(scene, camera);
    if (first) { first = false; document.title = 'amloc view: ready'; }
  }
  animate();
})();
)JS";

constexpr const char* kCss = R"CSS(
html, body { margin: 0; height: 100%; overflow: hidden; font: 13px sans-serif; }
#view { position: absolute; inset: 0; }
#info { position: absolute; top: 8px; left: 8px; background: rgba(255,255,255,0.85);
        border: 1px solid #aaa; padding: 6px 8px; max-width: 360px; }
#info h1 { font-size: 14px; margin: 0 0 4px 0; }
#info label { display: block; white-space: nowrap; }
.swatch { display: inline-block; width: 10px; height: 10px; border: 1px solid #444; }
.bar { height: 12px; margin-top: 6px; border: 1px solid #444; }
.barlabel { display: flex; justify-content: space-between; }
.hint { color: #555; margin-top: 4px; }
)CSS";

}  // namespace

std::string ViewerHtml(const VizScene& scene, const ViewerOptions& options) {
  const std::string three = ReadScript(options.three_js);
  const std::string controls = ReadScript(options.orbit_controls_js);
  std::ostringstream config;
  config << "{\"point_size_px\": " << options.point_size_px << ", \"background\": \""
         << options.background << "\"}";
  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\">\n<title>amloc view: "
    << HtmlEscape(scene.title) << "</title>\n<style>" << kCss << "</style>\n</head><body>\n"
    << "<div id=\"view\"></div>\n<div id=\"info\"><h1>amloc view</h1><div>"
    << HtmlEscape(scene.title) << "</div></div>\n"
    << kSceneOpen << EscapeForScript(SceneToJson(scene)) << "</script>\n"
    << "<script id=\"amloc-config\" type=\"application/json\">" << EscapeForScript(config.str())
    << "</script>\n"
    << "<script>\n" << three << "\n</script>\n"
    << "<script>\n" << controls << "\n</script>\n"
    << "<script>" << kViewerJs << "</script>\n"
    << "<div id=\"hint\" class=\"hint\" style=\"position:absolute;bottom:6px;left:8px\">"
       "drag: orbit, right-drag: pan, wheel: zoom</div>\n</body></html>\n";
  return h.str();
}

void WriteViewerHtml(const std::string& path, const VizScene& scene,
                     const ViewerOptions& options) {
  WriteFileAtomically(path, ViewerHtml(scene, options));
}

std::string ExtractSceneJson(const std::string& html) {
  const size_t a = html.find(kSceneOpen);
  if (a == std::string::npos) throw InputError("", "", "", "no amloc-scene element in the page");
  const size_t start = a + std::string(kSceneOpen).size();
  const size_t end = html.find("</script>", start);
  if (end == std::string::npos) throw InputError("", "", "", "unterminated amloc-scene element");
  return html.substr(start, end - start);
}

}  // namespace amloc::viz
