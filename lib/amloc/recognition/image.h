// Grey images for the recognition experiments, without exposing OpenCV in the
// public API (OpenCV is a private dependency of this module).
//
// Pixel convention (OpenCV's, used throughout this module): pixel (x, y) is
// the sample at integer coordinates, its centre is (x, y); the image spans
// [-0.5, W - 0.5) x [-0.5, H - 0.5). Homographies in this module map these
// coordinates.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace amloc::recognition {

// 8-bit grey image, row-major, no padding.
struct GrayImage {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> data;  // width * height values

  GrayImage() = default;
  GrayImage(int w, int h, uint8_t fill = 0)
      : width(w), height(h), data(static_cast<size_t>(w) * h, fill) {}
  bool empty() const { return width <= 0 || height <= 0; }
  uint8_t at(int x, int y) const { return data[static_cast<size_t>(y) * width + x]; }
  uint8_t& at(int x, int y) { return data[static_cast<size_t>(y) * width + x]; }
};

// Reads any image file OpenCV can decode (PNG, JPEG, PGM/PPM, ...) and
// converts it to grey (ITU-R BT.601 luma, OpenCV's cvtColor). Throws
// InputError(path, "", "image", ...) when the file is missing or can't be
// decoded.
GrayImage ReadGrayImage(const std::string& path);

// Writes a PNG atomically (temp + rename). Throws InputError on failure.
void WriteGrayImagePng(const GrayImage& image, const std::string& path);

// The embedded default texture: seeded multi-scale value noise plus random
// discs and rectangles, contrast-stretched to [0, 255]. Octaves have
// wavelengths from width/4 down to 4 px (amplitude proportional to the
// wavelength^0.7, a roughly natural-image 1/f-like spectrum), so corners exist
// at every pyramid level. Same seed -> same image, bit for bit.
GrayImage ProceduralTexture(int width, int height, uint64_t seed);

}  // namespace amloc::recognition
