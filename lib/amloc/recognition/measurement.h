// Recognition-probability measurements (paper Sec. V-A, Fig. 7).
//
// Planar-target protocol: the reference (source) view sees the target
// fronto-parallel at `source_distance`; query views are
//   "arc":    ArcView(a, arc_radius) for a in [arc_min_deg, arc_max_deg]
//             (Fig. 7a, viewing angle),
//   "closer": AxisView(s * source_distance) for s from 1 down to
//             closer_min_scale (Fig. 7b, decreasing distance),
//   "away":   AxisView(s * source_distance) for s from 1 up to away_max_scale
//             (Fig. 7c, increasing distance),
// with s geometrically spaced. Each reference feature back-projects to its
// target point X; its relative scale is s = ||X - c_query|| / ||X - c_source||
// (Eq. 6) and its viewing angle alpha = angle(c_source - X, c_query - X)
// (Eq. 5, with the point's patch normal taken as its ray to the source
// camera, as PTAM does; alpha = 0 for the reference pose itself). query_from_source = H_query * H_source^-1 with H = K [r1 r2 t].
//
// Real-image protocol (Oxford affine sequences): img1 is the source, img2..6
// the queries with the ground-truth H1toNp; s = 1 / sqrt|det dH/dx| at the
// feature (homography.h), alpha = the nominal viewpoint angle for graf
// (20, 30, 40, 50, 60 degrees for img2..6), unknown (NaN) otherwise.
//
// One record per (pipeline, protocol, texture, seed, view, level).
#pragma once

#include <cstdint>
#include <istream>
#include <ostream>
#include <string>
#include <vector>

#include "amloc/recognition/image.h"
#include "amloc/recognition/pipeline.h"
#include "amloc/recognition/planar_target.h"

namespace amloc::recognition {

struct MeasurementRecord {
  std::string pipeline;   // "ptam", "orb", "sift"
  std::string protocol;   // "arc", "closer", "away", "real"
  std::string texture;    // texture or sequence name (no commas)
  uint64_t seed = 0;      // render noise / procedural texture seed
  int view = 0;           // index within the protocol
  int level = 0;          // level group 0..3
  double nominal = 0.0;   // arc: angle (deg); closer/away: s; real: image number N
  double mean_s = 0.0;    // mean relative scale over the recognisable features (NaN if none)
  double mean_alpha_deg = 0.0;  // mean viewing angle (deg) over them (NaN if none/unknown)
  int recognisable = 0;   // features predicted inside the query image
  int recognised = 0;     // of those, found by the pipeline
  double Ratio() const;   // recognised / recognisable, NaN if none recognisable
};

// CSV with header
//   pipeline,protocol,texture,seed,view,level,nominal,mean_s,mean_alpha_deg,
//   recognisable,recognised,ratio
// (NaN written as "nan"; the ratio column is informative and re-derived on
// reading).
void WriteMeasurementsCsv(const std::vector<MeasurementRecord>& records, std::ostream& out);
void WriteMeasurementsCsv(const std::vector<MeasurementRecord>& records, const std::string& path);
// Strict reader: InputError(source, "line N", field, ...) on a wrong header,
// a wrong number of fields, a bad number or an inconsistent count.
std::vector<MeasurementRecord> ReadMeasurementsCsv(std::istream& in, const std::string& source);
std::vector<MeasurementRecord> ReadMeasurementsCsv(const std::string& path);

struct PlanarProtocolOptions {
  // Target size (metres).
  PlanarTarget target;
  // The virtual camera.
  VirtualCamera camera;
  // Rendering (noise, background, mip-mapping).
  RenderOptions render;
  // Distance of the fronto-parallel reference view, metres.
  double source_distance = 2.0;
  // Radius of the arc of viewing-angle queries, metres (the paper's 2 m).
  double arc_radius = 2.0;
  // Viewing angles of the arc, degrees (inclusive range, step).
  double arc_min_deg = -80.0;
  double arc_max_deg = 80.0;
  double arc_step_deg = 5.0;
  // Smallest relative scale of the "closer" series and largest of "away".
  double closer_min_scale = 0.1;
  double away_max_scale = 4.0;
  // Scale samples per octave (factor 2) of s, geometric, both series.
  int scale_steps_per_octave = 6;
  // Which series to run.
  bool run_arc = true;
  bool run_closer = true;
  bool run_away = true;
  void Check() const;
};

// A texture for the planar target: a name and its pixels.
struct Texture {
  std::string name;
  GrayImage image;
};
// The embedded procedural texture (2048 x 1024 for the 2:1 target), named
// "procedural-<seed>".
Texture MakeProceduralTexture(uint64_t seed);
// A photo as texture, centrally cropped to the target's aspect ratio.
// InputError if unreadable.
Texture LoadTexture(const std::string& path, const std::string& name, double aspect);

// Runs the planar-target protocol for one texture, seed and pipeline. Throws
// InputError when the target doesn't enter the reference view (less than 5%
// of it inside the image) or yields no reference feature on it.
std::vector<MeasurementRecord> MeasurePlanar(const Texture& texture, uint64_t seed,
                                             PipelineKind pipeline,
                                             const PipelineOptions& pipeline_options,
                                             const PlanarProtocolOptions& options);

// The nominal viewpoint angles of an Oxford sequence by name (graf: 20..60
// deg for img2..6), empty when the sequence has none.
std::vector<double> OxfordNominalAngles(const std::string& sequence_name);

// Runs the real-image protocol on an Oxford-style folder (img1.png ..
// imgN.png, H1to2p .. H1toNp; .ppm/.pgm accepted too). Missing or bad files
// throw InputError.
std::vector<MeasurementRecord> MeasureRealSequence(const std::string& dir,
                                                   PipelineKind pipeline,
                                                   const PipelineOptions& pipeline_options);

}  // namespace amloc::recognition
