#include "amloc/recognition/image.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "amloc/core/atomic_file.h"
#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/rng.h"
#include "amloc/recognition/cv_bridge.h"

namespace amloc::recognition {

GrayImage ReadGrayImage(const std::string& path) {
  if (!std::filesystem::is_regular_file(path)) {
    throw InputError(path, "", "image", "no such file");
  }
  cv::Mat mat;
  try {
    mat = cv::imread(path, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    throw InputError(path, "", "image", std::string("cannot decode image: ") + e.what());
  }
  if (mat.empty()) {
    throw InputError(path, "", "image", "cannot decode image (not an image file OpenCV reads)");
  }
  return internal::FromMat(mat);
}

void WriteGrayImagePng(const GrayImage& image, const std::string& path) {
  THROW_CHECK(!image.empty());
  std::vector<uint8_t> buffer;
  if (!cv::imencode(".png", internal::AsMat(image), buffer)) {
    throw InputError(path, "", "image", "PNG encoding failed");
  }
  WriteFileAtomically(path, std::string(buffer.begin(), buffer.end()));
}

GrayImage ProceduralTexture(int width, int height, uint64_t seed) {
  THROW_CHECK_GT(width, 8);
  THROW_CHECK_GT(height, 8);
  Rng rng(seed);
  cv::Mat acc(height, width, CV_32FC1, cv::Scalar(0));
  // Value noise: a coarse grid of uniform values, bicubically enlarged.
  for (double wavelength = std::max(width, height) / 4.0; wavelength >= 4.0;
       wavelength /= 2.0) {
    const int gw = static_cast<int>(std::ceil(width / wavelength)) + 3;
    const int gh = static_cast<int>(std::ceil(height / wavelength)) + 3;
    cv::Mat grid(gh, gw, CV_32FC1);
    for (int y = 0; y < gh; ++y) {
      for (int x = 0; x < gw; ++x) grid.at<float>(y, x) = static_cast<float>(rng.Uniform(-1, 1));
    }
    cv::Mat big;
    cv::resize(grid, big, cv::Size(), wavelength, wavelength, cv::INTER_CUBIC);
    const float amplitude = static_cast<float>(std::pow(wavelength, 0.7));
    acc += amplitude * big(cv::Rect(0, 0, width, height));
  }
  // Discs and rectangles with sharp edges: corners for FAST at every scale.
  double lo, hi;
  cv::minMaxLoc(acc, &lo, &hi);
  const double range = hi - lo;
  const int num_shapes = std::max(8, width * height / 4000);
  for (int i = 0; i < num_shapes; ++i) {
    const double size = std::exp(rng.Uniform(std::log(3.0), std::log(std::min(width, height) / 6.0)));
    const cv::Point centre(static_cast<int>(rng.Uniform(0, width)),
                           static_cast<int>(rng.Uniform(0, height)));
    const double value = lo + range * rng.Uniform(0.0, 1.0);
    if (rng.Bernoulli(0.5)) {
      cv::circle(acc, centre, static_cast<int>(size), cv::Scalar(value), cv::FILLED, cv::LINE_8);
    } else {
      const double aspect = rng.Uniform(0.4, 2.5);
      const cv::Size2f box(static_cast<float>(size * 2), static_cast<float>(size * 2 * aspect));
      const cv::RotatedRect rect(centre, box, static_cast<float>(rng.Uniform(0, 180)));
      cv::Point2f corners_f[4];
      rect.points(corners_f);
      std::vector<cv::Point> corners;
      for (const auto& p : corners_f) corners.emplace_back(cvRound(p.x), cvRound(p.y));
      cv::fillConvexPoly(acc, corners, cv::Scalar(value), cv::LINE_8);
    }
  }
  cv::minMaxLoc(acc, &lo, &hi);
  cv::Mat out;
  acc.convertTo(out, CV_8UC1, 255.0 / std::max(hi - lo, 1e-9), -lo * 255.0 / std::max(hi - lo, 1e-9));
  return internal::FromMat(out);
}

}  // namespace amloc::recognition
