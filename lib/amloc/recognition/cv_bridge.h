// Internal (not part of the public API): GrayImage <-> cv::Mat.
#pragma once

#include <opencv2/core.hpp>

#include "amloc/recognition/image.h"

namespace amloc::recognition::internal {

// A cv::Mat header over the image's buffer (no copy; the image must outlive it).
inline cv::Mat AsMat(const GrayImage& image) {
  return cv::Mat(image.height, image.width, CV_8UC1,
                 const_cast<uint8_t*>(image.data.data()));
}

inline GrayImage FromMat(const cv::Mat& mat) {
  CV_Assert(mat.type() == CV_8UC1);
  GrayImage image(mat.cols, mat.rows);
  for (int y = 0; y < mat.rows; ++y) {
    const uint8_t* row = mat.ptr<uint8_t>(y);
    std::copy(row, row + mat.cols, image.data.begin() + static_cast<size_t>(y) * mat.cols);
  }
  return image;
}

}  // namespace amloc::recognition::internal
