// Renders a model's mesh (shaded, orthographic, front and side views) with
// its landmark overlay, to check landmark maps and shapes by eye:
//   headfit_model_preview MODEL OUT.png [--random SEED]
#include <algorithm>
#include <cmath>
#include <iostream>
#include <opencv2/imgproc.hpp>
#include <random>

#include "models/model.h"
#include "render/image_codec.h"

namespace {

using headfit::Vertices;

// Draws one orthographic view: image x along `right`, image up along `up`.
void RenderView(const headfit::HeadModel& model, const Vertices& v, const Eigen::Vector3d& right,
                const Eigen::Vector3d& up, cv::Mat* image, int x0, int size) {
  const Eigen::Vector3d toward = right.cross(up);  // points at the viewer
  const headfit::Faces& f = model.GetFaces();
  Eigen::Vector3d lo = v.colwise().minCoeff().transpose();
  Eigen::Vector3d hi = v.colwise().maxCoeff().transpose();
  const double extent = (hi - lo).maxCoeff();
  const Eigen::Vector3d center = 0.5 * (lo + hi);
  const double scale = 0.9 * size / extent;
  auto project = [&](const Eigen::Vector3d& p, double* depth) {
    const Eigen::Vector3d d = p - center;
    *depth = d.dot(toward);
    return Eigen::Vector2d(x0 + size / 2 + scale * d.dot(right), size / 2 - scale * d.dot(up));
  };
  cv::Mat zbuf(size, size, CV_64F, cv::Scalar(-1e300));
  const Eigen::Vector3d light = (toward + 0.5 * up + 0.3 * right).normalized();
  for (int t = 0; t < f.rows(); ++t) {
    Eigen::Vector3d p[3];
    Eigen::Vector2d q[3];
    double z[3];
    for (int c = 0; c < 3; ++c) {
      p[c] = v.row(f(t, c)).transpose();
      q[c] = project(p[c], &z[c]);
    }
    const Eigen::Vector3d n = (p[1] - p[0]).cross(p[2] - p[0]).normalized();
    if (n.dot(toward) <= 0) continue;
    const int shade = static_cast<int>(40 + 200 * std::max(0.0, n.dot(light)));
    const int xmin =
        std::max(0, static_cast<int>(std::floor(std::min({q[0].x(), q[1].x(), q[2].x()}))) - x0);
    const int xmax = std::min(
        size - 1, static_cast<int>(std::ceil(std::max({q[0].x(), q[1].x(), q[2].x()}))) - x0);
    const int ymin =
        std::max(0, static_cast<int>(std::floor(std::min({q[0].y(), q[1].y(), q[2].y()}))));
    const int ymax =
        std::min(size - 1, static_cast<int>(std::ceil(std::max({q[0].y(), q[1].y(), q[2].y()}))));
    const double area =
        (q[1] - q[0]).x() * (q[2] - q[0]).y() - (q[1] - q[0]).y() * (q[2] - q[0]).x();
    if (std::abs(area) < 1e-12) continue;
    for (int y = ymin; y <= ymax; ++y) {
      for (int x = xmin; x <= xmax; ++x) {
        const Eigen::Vector2d s(x + x0 + 0.5, y + 0.5);
        const double w1 =
            ((s - q[0]).x() * (q[2] - q[0]).y() - (s - q[0]).y() * (q[2] - q[0]).x()) / area;
        const double w2 =
            ((q[1] - q[0]).x() * (s - q[0]).y() - (q[1] - q[0]).y() * (s - q[0]).x()) / area;
        const double w0 = 1 - w1 - w2;
        if (w0 < 0 || w1 < 0 || w2 < 0) continue;
        const double depth = w0 * z[0] + w1 * z[1] + w2 * z[2];
        if (depth <= zbuf.at<double>(y, x)) continue;
        zbuf.at<double>(y, x) = depth;
        image->at<cv::Vec3b>(y, x + x0) = cv::Vec3b(shade, shade, shade);
      }
    }
  }
  for (const auto& b : model.Landmarks().bindings) {
    double depth = 0;
    const Eigen::Vector2d q = project(model.Landmarks().Position(b, v, f), &depth);
    const cv::Point pt(static_cast<int>(q.x()), static_cast<int>(q.y()));
    const bool right_side = b.ibug_index <= 8 || (b.ibug_index >= 18 && b.ibug_index <= 22) ||
                            (b.ibug_index >= 37 && b.ibug_index <= 42);
    cv::circle(*image, pt, 3, right_side ? cv::Scalar(0, 0, 255) : cv::Scalar(0, 200, 0), -1);
    cv::putText(*image, std::to_string(b.ibug_index), pt + cv::Point(3, -3), cv::FONT_HERSHEY_PLAIN,
                0.7, cv::Scalar(255, 128, 0));
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::cerr << "usage: headfit_model_preview MODEL OUT.png [--random SEED]\n";
    return 2;
  }
  try {
    auto model = headfit::LoadModel(argv[1]);
    Eigen::VectorXd alpha = model->NeutralAlpha();
    if (argc >= 5 && std::string(argv[3]) == "--random") {
      std::mt19937 rng(static_cast<unsigned>(std::stoi(argv[4])));
      std::uniform_real_distribution<double> u(0.0, 1.0);
      for (int k = 0; k < alpha.size(); ++k) {
        if (model->Params()[k].fitted) alpha[k] = u(rng);
      }
    }
    const Vertices v = model->Evaluate(alpha);
    const int size = 800;
    cv::Mat image(size, 2 * size, CV_8UC3, cv::Scalar(60, 30, 30));
    const Eigen::Vector3d up = model->Frame().up;
    const Eigen::Vector3d fwd = model->Frame().forward;
    // Front view: the viewer faces the head, so image right = up x forward
    // (the subject's left). Side view: from the subject's right.
    RenderView(*model, v, up.cross(fwd), up, &image, 0, size);
    RenderView(*model, v, fwd, up, &image, size, size);
    headfit::WriteImageAtomic(argv[2], image);
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
