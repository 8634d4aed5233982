#include "plot.hpp"

#include <algorithm>
#include <cavla_common/errors.hpp>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace cavla::cli {

cv::Mat bgr_of(const RgbdFrame& f) {
  cv::Mat rgb(f.rgb.height, f.rgb.width, CV_8UC3, const_cast<std::uint8_t*>(f.rgb.data.data())), bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

cv::Scalar palette(size_t i) {
  static const cv::Scalar colours[] = {{180, 119, 31},  {14, 127, 255}, {44, 160, 44},   {40, 39, 214},
                                       {189, 103, 148}, {75, 86, 140},  {194, 119, 227}, {127, 127, 127}};
  return colours[i % 8];
}

namespace {

std::string tick_text(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, std::abs(v) >= 100 || v == 0.0 ? "%.0f" : std::abs(v) >= 1 ? "%.2g" : "%.2g", v);
  return buf;
}

// A "nice" tick step covering the span in about `count` steps.
double nice_step(double span, int count) {
  const double raw = span / count, mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double r = raw / mag;
  return (r < 1.5 ? 1.0 : r < 3.5 ? 2.0 : r < 7.5 ? 5.0 : 10.0) * mag;
}

}  // namespace

cv::Mat Chart::render(int width, int height) const {
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 70, right = 20, top = 34, bottom = 46;
  double x0 = std::numeric_limits<double>::max(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const auto& s : series) {
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      x0 = std::min(x0, s.x[i]);
      x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, s.y[i]);
      y1 = std::max(y1, s.y[i]);
    }
  }
  if (x0 > x1) x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  if (x1 - x0 < 1e-12) x0 -= 0.5, x1 += 0.5;
  if (y1 - y0 < 1e-12) y0 -= 0.5, y1 += 0.5;
  const double pad = 0.05 * (y1 - y0);
  y0 -= pad;
  y1 += pad;
  const int pw = width - left - right, ph = height - top - bottom;
  if (equal_aspect) {  // widen the tighter axis so one metre is as long on both
    const double sx = (x1 - x0) / pw, sy = (y1 - y0) / ph, s = std::max(sx, sy);
    const double cx = 0.5 * (x0 + x1), cy = 0.5 * (y0 + y1);
    x0 = cx - 0.5 * s * pw, x1 = cx + 0.5 * s * pw, y0 = cy - 0.5 * s * ph, y1 = cy + 0.5 * s * ph;
  }
  auto px = [&](double x, double y) {
    return cv::Point(left + static_cast<int>(std::lround((x - x0) / (x1 - x0) * pw)),
                     top + ph - static_cast<int>(std::lround((y - y0) / (y1 - y0) * ph)));
  };
  const cv::Scalar grey(200, 200, 200), black(40, 40, 40);
  const double xs = nice_step(x1 - x0, 6), ys = nice_step(y1 - y0, 5);
  for (double x = std::ceil(x0 / xs) * xs; x <= x1 + 1e-12; x += xs) {
    cv::line(img, px(x, y0), px(x, y1), grey, 1);
    cv::putText(img, tick_text(std::abs(x) < 1e-12 ? 0.0 : x), px(x, y0) + cv::Point(-12, 16), cv::FONT_HERSHEY_SIMPLEX,
                0.38, black, 1, cv::LINE_AA);
  }
  for (double y = std::ceil(y0 / ys) * ys; y <= y1 + 1e-12; y += ys) {
    cv::line(img, px(x0, y), px(x1, y), grey, 1);
    cv::putText(img, tick_text(std::abs(y) < 1e-12 ? 0.0 : y), px(x0, y) + cv::Point(-48, 4), cv::FONT_HERSHEY_SIMPLEX,
                0.38, black, 1, cv::LINE_AA);
  }
  cv::rectangle(img, cv::Point(left, top), cv::Point(left + pw, top + ph), black, 1);
  cv::putText(img, title, cv::Point(left, 22), cv::FONT_HERSHEY_SIMPLEX, 0.55, black, 1, cv::LINE_AA);
  cv::putText(img, x_label, cv::Point(left + pw / 2 - 40, height - 10), cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1,
              cv::LINE_AA);
  cv::putText(img, y_label, cv::Point(4, top - 6), cv::FONT_HERSHEY_SIMPLEX, 0.42, black, 1, cv::LINE_AA);
  // Clip drawing to the plot area.
  cv::Mat area = img(cv::Rect(left, top, pw + 1, ph + 1));
  const cv::Point offset(-left, -top);
  for (const auto& s : series) {
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (s.markers) {
        cv::circle(area, px(s.x[i], s.y[i]) + offset, 3, s.colour, cv::FILLED, cv::LINE_AA);
      } else if (i > 0 && (!s.dashed || (i / 6) % 2 == 0)) {
        cv::line(area, px(s.x[i - 1], s.y[i - 1]) + offset, px(s.x[i], s.y[i]) + offset, s.colour, 2, cv::LINE_AA);
      }
    }
  }
  int ly = top + 14;
  for (const auto& s : series) {
    if (s.label.empty()) continue;
    const cv::Point p(left + pw - 170, ly);
    if (s.markers) {
      cv::circle(img, p + cv::Point(10, -4), 3, s.colour, cv::FILLED, cv::LINE_AA);
    } else {
      cv::line(img, p + cv::Point(0, -4), p + cv::Point(20, -4), s.colour, 2, cv::LINE_AA);
    }
    cv::putText(img, s.label, p + cv::Point(26, 0), cv::FONT_HERSHEY_SIMPLEX, 0.4, black, 1, cv::LINE_AA);
    ly += 16;
  }
  return img;
}

void write_charts_png(const std::string& path, const std::vector<Chart>& charts, int columns, int width, int height) {
  if (charts.empty()) throw Error("write_charts_png: no charts");
  std::vector<cv::Mat> rows;
  for (size_t i = 0; i < charts.size(); i += static_cast<size_t>(columns)) {
    std::vector<cv::Mat> cells;
    for (size_t j = i; j < i + static_cast<size_t>(columns); ++j) {
      cells.push_back(j < charts.size() ? charts[j].render(width, height)
                                        : cv::Mat(height, width, CV_8UC3, cv::Scalar(255, 255, 255)));
    }
    cv::Mat row;
    cv::hconcat(cells, row);
    rows.push_back(row);
  }
  cv::Mat sheet;
  cv::vconcat(rows, sheet);
  if (!cv::imwrite(path, sheet)) throw Error("cannot write '" + path + "'");
}

}  // namespace cavla::cli
