// Typed ids and sentinels shared by every module.
#pragma once

#include <cstdint>
#include <limits>

namespace amloc {

// Ids follow COLMAP's conventions: unsigned integers with an all-ones
// "invalid" sentinel. They are distinct typedefs so that signatures document
// which kind of id they take.
using camera_t = uint32_t;
using keyframe_t = uint32_t;
using point3D_t = uint64_t;
// Index of a 2D feature inside its keyframe's feature list.
using feature_t = uint32_t;
// Timestamps are int64 nanoseconds.
using timestamp_t = int64_t;

inline constexpr camera_t kInvalidCameraId = std::numeric_limits<camera_t>::max();
inline constexpr keyframe_t kInvalidKeyframeId = std::numeric_limits<keyframe_t>::max();
inline constexpr point3D_t kInvalidPoint3DId = std::numeric_limits<point3D_t>::max();
inline constexpr feature_t kInvalidFeatureIdx = std::numeric_limits<feature_t>::max();

}  // namespace amloc
