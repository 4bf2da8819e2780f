// The gallery's drawing helpers: capsule figures the toon renderer can cull, the translucent
// layer composite, captions that wrap instead of cutting numbers off, and the line plot.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <map>
#include <utility>
#include <vector>

#include "core/common/error.hpp"
#include "core/render/capsule_mesh.hpp"
#include "core/render/caption.hpp"
#include "core/render/layer_composite.hpp"
#include "core/render/line_plot.hpp"

namespace tr = toonstage::render;

namespace {

TEST(CapsuleMesh, EveryPieceIsClosedAndWoundOutwards) {
  Eigen::MatrixX3d p(3, 3);
  p << 0, 0, 0, 0, 1, 0, 0.5, 1.5, 0.2;
  const std::vector<std::pair<int, int>> segs = {{0, 1}, {1, 2}};
  tr::CapsuleStyle st;
  st.radius = 0.05;
  const auto m = tr::capsule_mesh(p, segs, st);
  // Closed and consistently wound: each directed edge once, and its reverse once.
  std::map<std::pair<int, int>, int> directed;
  for (int f = 0; f < m.F.rows(); ++f)
    for (int c = 0; c < 3; ++c) ++directed[{m.F(f, c), m.F(f, (c + 1) % 3)}];
  for (const auto& [e, n] : directed) {
    EXPECT_EQ(n, 1);
    EXPECT_EQ(directed.count({e.second, e.first}), 1u);
  }
  // Outwards: each face's normal agrees with its vertices' normals.
  for (int f = 0; f < m.F.rows(); ++f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a);
    const Eigen::Vector3d vn = m.N.row(m.F(f, 0)) + m.N.row(m.F(f, 1)) + m.N.row(m.F(f, 2));
    EXPECT_GT(n.dot(vn), 0) << "face " << f;
  }
  EXPECT_EQ(m.C.rows(), m.V.rows());
  const std::vector<std::pair<int, int>> bad = {{0, 3}};
  EXPECT_THROW(tr::capsule_mesh(p, bad, st), toonstage::Error);
}

TEST(LayerComposite, BlendsByOpacityWhereTheMaskIs) {
  cv::Mat canvas(2, 2, CV_8UC3, cv::Scalar(200, 200, 200));
  const cv::Mat layer(2, 2, CV_8UC3, cv::Scalar(0, 100, 0));
  cv::Mat mask = cv::Mat::zeros(2, 2, CV_8UC1);
  mask.at<std::uint8_t>(0, 0) = 255;
  tr::composite_layer(canvas, layer, mask, 0.5);
  EXPECT_EQ(canvas.at<cv::Vec3b>(0, 0), cv::Vec3b(100, 150, 100));
  EXPECT_EQ(canvas.at<cv::Vec3b>(1, 1), cv::Vec3b(200, 200, 200));
  EXPECT_THROW(tr::composite_layer(canvas, layer, mask, 1.5), toonstage::Error);
  EXPECT_THROW(tr::composite_layer(canvas, layer, cv::Mat(3, 3, CV_8UC1), 1), toonstage::Error);
}

TEST(Caption, LongLinesWrapBelowTheImage) {
  const cv::Mat img(40, 200, CV_8UC3, cv::Scalar(0, 0, 0));
  const cv::Mat one = tr::with_caption(img, {"short"});
  const cv::Mat wrapped = tr::with_caption(
      img, {"a much longer caption line with sigma 0.050 s and A 1.00 that cannot fit"});
  EXPECT_EQ(one.cols, 200);
  EXPECT_GT(one.rows, 40);
  EXPECT_GT(wrapped.rows, one.rows + 20);  // several lines
  EXPECT_EQ(wrapped(cv::Rect(0, 0, 200, 40)).at<cv::Vec3b>(10, 10), cv::Vec3b(0, 0, 0));
}

TEST(LinePlot, DrawsItsSeriesAndRefusesMismatchedOnes) {
  tr::LinePlot plot;
  plot.series.push_back({{0, 1, 2}, {0, 1, 0}, cv::Scalar(255, 0, 0), 2, "up and down"});
  plot.marks.push_back({1, 1, "peak", cv::Scalar(0, 0, 255)});
  const cv::Mat img = tr::draw_plot(plot, 300, 200);
  ASSERT_EQ(img.size(), cv::Size(300, 200));
  int blue = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const auto& p = img.at<cv::Vec3b>(y, x);
      blue += p[0] > 200 && p[1] < 80 && p[2] < 80;
    }
  EXPECT_GT(blue, 200);
  plot.series.push_back({{0, 1}, {0}, cv::Scalar(), 1, ""});
  EXPECT_THROW(tr::draw_plot(plot, 300, 200), toonstage::Error);
}

}  // namespace
