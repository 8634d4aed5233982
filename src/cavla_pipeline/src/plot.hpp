#pragma once
// Private to `cavla`: small line charts rendered with OpenCV, for the PNG reports.

#include <cavla_common/types.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace cavla::cli {

struct Series {
  std::string label;
  std::vector<double> x, y;
  cv::Scalar colour;     ///< BGR
  bool markers = false;  ///< dots instead of a line
  bool dashed = false;
};

/// One chart: axes with ticks, title, labels, a legend, and any number of series.
struct Chart {
  std::string title, x_label, y_label;
  std::vector<Series> series;
  bool equal_aspect = false;  ///< same scale on both axes (top and side views of a path)

  cv::Mat render(int width = 640, int height = 400) const;
};

/// Charts stacked in a grid of `columns` and written as one PNG. Throws cavla::Error on failure.
void write_charts_png(const std::string& path, const std::vector<Chart>& charts, int columns = 1, int width = 640,
                      int height = 360);

/// A frame's RGB as an OpenCV BGR image (a copy).
cv::Mat bgr_of(const RgbdFrame& f);

/// A distinct colour per index (BGR).
cv::Scalar palette(size_t i);

}  // namespace cavla::cli
