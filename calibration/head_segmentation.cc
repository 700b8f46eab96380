#include "calibration/head_segmentation.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "core/config.h"
#include "core/error.h"

namespace headfit {

namespace {

// 0-based iBUG indices of the points that orient the head.
constexpr int kChin = 8;
constexpr int kNoseTip = 30;
constexpr int kFirstBrow = 17;
constexpr int kLastBrow = 26;

// A head outline may run along the seed regions for this fraction of its
// length before the mask is taken for a failure (see RunsAlongSeeds).
constexpr double kMaxOutlineOnSeeds = 0.02;

// GrabCut needs both colour models to have a few samples per component.
constexpr int kMinSeedPixels = 64;

// The head in the photo's frame: `up` from the chin to the brows (heads are
// not always upright), `right` orthogonal to it, and the landmarks' extent
// along both. `size` is the face's scale in pixels (about the chin-to-brow
// distance); every region below is a multiple of it.
struct HeadFrame {
  cv::Point2d up{0, -1};
  cv::Point2d right{1, 0};
  double right_min = 0, right_max = 0;  // along `right`
  double up_min = 0, up_max = 0;        // along `up` (chin .. brows)
  double size = 1;
  // -1 .. 1: where the nose tip sits across the face; a turned head has its
  // back on the other side, where the head extends far beyond the landmarks.
  double yaw_cue = 0;

  cv::Point2d At(double along_right, double along_up) const {
    return along_right * right + along_up * up;
  }
};

HeadFrame MakeHeadFrame(const std::vector<cv::Point2d>& points, const ImageLandmarks& landmarks) {
  HeadFrame frame;
  cv::Point2d brows(0, 0);
  int num_brows = 0;
  for (int i = kFirstBrow; i <= kLastBrow; ++i) {
    if (!landmarks.points[i]) continue;
    brows += cv::Point2d(landmarks.points[i]->xy.x(), landmarks.points[i]->xy.y());
    ++num_brows;
  }
  if (num_brows > 0 && landmarks.points[kChin]) {
    const cv::Point2d chin(landmarks.points[kChin]->xy.x(), landmarks.points[kChin]->xy.y());
    const cv::Point2d up = brows / num_brows - chin;
    const double length = std::hypot(up.x, up.y);
    // A face upside down or lying flat in a photo is not what the seeds
    // assume; keep image up unless the tilt is moderate.
    if (length > 0 && -up.y / length > 0.5) frame.up = up / length;
  }
  frame.right = cv::Point2d(-frame.up.y, frame.up.x);
  frame.right_min = frame.up_min = 1e300;
  frame.right_max = frame.up_max = -1e300;
  for (const auto& p : points) {
    const double a = p.dot(frame.right), b = p.dot(frame.up);
    frame.right_min = std::min(frame.right_min, a);
    frame.right_max = std::max(frame.right_max, a);
    frame.up_min = std::min(frame.up_min, b);
    frame.up_max = std::max(frame.up_max, b);
  }
  const double height = frame.up_max - frame.up_min;
  const double width = frame.right_max - frame.right_min;
  frame.size = std::max({height, 0.75 * width, 8.0});
  if (landmarks.points[kNoseTip] && width > 0) {
    const cv::Point2d nose(landmarks.points[kNoseTip]->xy.x(), landmarks.points[kNoseTip]->xy.y());
    const double centre = 0.5 * (frame.right_min + frame.right_max);
    frame.yaw_cue = std::clamp((nose.dot(frame.right) - centre) / (0.5 * width), -1.0, 1.0);
  }
  return frame;
}

// The four corners of the box [a0, a1] x [b0, b1] of the head frame.
std::vector<cv::Point2d> FrameBox(const HeadFrame& frame, double a0, double a1, double b0,
                                  double b1) {
  return {frame.At(a0, b0), frame.At(a1, b0), frame.At(a1, b1), frame.At(a0, b1)};
}

// Fills the ellipse inscribed in a box of the head frame (given by corners
// in target pixels).
void FillInscribedEllipse(cv::Mat& mask, const std::vector<cv::Point2f>& box,
                          const HeadFrame& frame, uchar value) {
  const cv::Point2f centre = 0.25f * (box[0] + box[1] + box[2] + box[3]);
  const float width = static_cast<float>(cv::norm(box[1] - box[0]));
  const float height = static_cast<float>(cv::norm(box[3] - box[0]));
  const float angle = static_cast<float>(std::atan2(frame.right.y, frame.right.x) * 180.0 / CV_PI);
  cv::ellipse(mask, cv::RotatedRect(centre, cv::Size2f(width, height), angle), cv::Scalar(value),
              cv::FILLED, cv::LINE_8);
}

// Points from full-resolution pixels to those of a crop at `origin` scaled by
// (sx, sy) with OpenCV's resize convention (pixel centres at integers).
std::vector<cv::Point2f> ToCrop(const std::vector<cv::Point2d>& points, cv::Point origin, double sx,
                                double sy) {
  std::vector<cv::Point2f> out;
  out.reserve(points.size());
  for (const auto& p : points) {
    out.emplace_back(static_cast<float>((p.x - origin.x + 0.5) * sx - 0.5),
                     static_cast<float>((p.y - origin.y + 0.5) * sy - 0.5));
  }
  return out;
}

std::vector<cv::Point> Rounded(const std::vector<cv::Point2f>& points) {
  std::vector<cv::Point> out;
  out.reserve(points.size());
  for (const auto& p : points) out.emplace_back(cvRound(p.x), cvRound(p.y));
  return out;
}

// The outer contour of `binary` (non-zero = head) that contains `seed`,
// filled: drops regions apart from the face and fills holes in it. Empty
// (all zero) when no region contains the seed.
cv::Mat KeepSeedRegion(const cv::Mat& binary, cv::Point seed) {
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(binary, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
  cv::Mat out = cv::Mat::zeros(binary.size(), CV_8U);
  for (int i = 0; i < static_cast<int>(contours.size()); ++i) {
    if (cv::pointPolygonTest(contours[i], seed, false) >= 0) {
      cv::drawContours(out, contours, i, cv::Scalar(255), cv::FILLED, cv::LINE_8);
      break;
    }
  }
  return out;
}

// True when the head's outline runs along the seeds for more than a few
// working pixels: along the sure head anywhere, or above the chin along the
// sure background (the probable region's edge or the photo's border; below
// the chin the neck and shoulders legitimately reach it). The cut then
// followed the seeds, not the head, as when the backdrop resembles the head
// or doubtful landmarks put the seeds off it.
bool RunsAlongSeeds(const cv::Mat& head, const cv::Mat& sure_head, const cv::Mat& sure_background,
                    const HeadFrame& frame, cv::Point origin, double sx, double sy) {
  cv::Mat inner, near_background;
  cv::erode(head, inner, cv::Mat(), cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::dilate(sure_background, near_background, cv::Mat());
  const cv::Mat outline = head & ~inner;
  std::vector<cv::Point> pixels;
  cv::findNonZero(outline, pixels);
  int above_chin = 0, on_background = 0, on_head = 0;
  for (const auto& p : pixels) {
    if (sure_head.at<uchar>(p)) ++on_head;
    const cv::Point2d full((p.x + 0.5) / sx - 0.5 + origin.x, (p.y + 0.5) / sy - 0.5 + origin.y);
    if (full.dot(frame.up) < frame.up_min) continue;
    ++above_chin;
    if (near_background.at<uchar>(p)) ++on_background;
  }
  const double allowed_on_head = std::max(3.0, kMaxOutlineOnSeeds * pixels.size());
  const double allowed_on_background = std::max(3.0, kMaxOutlineOnSeeds * above_chin);
  return on_head > allowed_on_head || on_background > allowed_on_background;
}

// Sets OpenCV's RNG of this thread to a fixed state and restores it after.
class FixedRngState {
 public:
  FixedRngState() : saved_(cv::theRNG().state) { cv::theRNG().state = 0x5eed5eedULL; }
  ~FixedRngState() { cv::theRNG().state = saved_; }
  FixedRngState(const FixedRngState&) = delete;
  FixedRngState& operator=(const FixedRngState&) = delete;

 private:
  uint64 saved_;
};

int CountLabel(const cv::Mat& mask, int label) { return cv::countNonZero(mask == label); }

}  // namespace

void HeadSegmentationOptions::Check() const { Schema().CheckValues(*this); }

const OptionSchema<HeadSegmentationOptions>& HeadSegmentationOptions::Schema() {
  using O = HeadSegmentationOptions;
  static const OptionSchema<O> schema =
      OptionSchema<O>("landmarks")
          .Flag("silhouette", &O::enabled,
                "Write a head mask per photo (GrabCut seeded by the landmarks), for "
                "calibrate's silhouette term.")
          .Number("silhouette_working_side_px", &O::working_side_px, Range::Closed(32, 4096),
                  "The crop around the head is scaled down to this shorter side for the first "
                  "GrabCut.")
          .Number("silhouette_iterations", &O::iterations, Range::Closed(1, 20),
                  "GrabCut iterations at that size.")
          .Number("silhouette_band_px", &O::band_px, Range::Closed(1, 64),
                  "Half width of the full-resolution band in which the outline is placed.");
  return schema;
}

HeadSegmentationOptions HeadSegmentationOptions::FromConfig(const Config& config) {
  return ReadOptions<HeadSegmentationOptions>(config);
}

cv::Mat SegmentHead(const cv::Mat& image, const ImageLandmarks& landmarks,
                    const HeadSegmentationOptions& options) {
  options.Check();
  if (image.empty() || image.depth() != CV_8U) return cv::Mat();
  std::vector<cv::Point2d> points;
  for (const auto& point : landmarks.points) {
    if (point && point->xy.allFinite()) points.emplace_back(point->xy.x(), point->xy.y());
  }
  if (static_cast<int>(points.size()) < kMinSegmentationLandmarks) return cv::Mat();
  cv::Mat bgr = image;
  if (image.channels() == 1) {
    cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, bgr, cv::COLOR_BGRA2BGR);
  } else if (image.channels() != 3) {
    return cv::Mat();
  }
  const cv::Rect image_rect(0, 0, bgr.cols, bgr.rows);

  // Seed regions in the head frame, in multiples of the face size s.
  // Probable region: the head is about 1.6x taller than the chin-to-brow
  // face and reaches further back than its width; everything beyond is sure
  // background. Initial head guess: an ellipse from below the chin to above
  // the brows, widened towards the back of a turned head.
  const HeadFrame frame = MakeHeadFrame(points, landmarks);
  const double s = frame.size;
  const std::vector<cv::Point2d> probable =
      FrameBox(frame, frame.right_min - 0.9 * s, frame.right_max + 0.9 * s, frame.up_min - 0.7 * s,
               frame.up_max + 1.1 * s);
  const double back = 0.15 * s + 0.6 * s * std::abs(frame.yaw_cue);
  const std::vector<cv::Point2d> head_guess =
      FrameBox(frame, frame.right_min - (frame.yaw_cue > 0 ? back : 0.15 * s),
               frame.right_max + (frame.yaw_cue < 0 ? back : 0.15 * s), frame.up_min - 0.15 * s,
               frame.up_max + 0.75 * s);
  std::vector<cv::Point2f> points_f(points.begin(), points.end()), hull_f;
  cv::convexHull(points_f, hull_f);
  const std::vector<cv::Point2d> hull(hull_f.begin(), hull_f.end());

  // The crop: the probable region with a rim of sure background, whose
  // colours the background model needs.
  std::vector<cv::Point2f> probable_f;
  for (const auto& p : probable) probable_f.emplace_back(p);
  const int rim = static_cast<int>(std::ceil(0.15 * s));
  cv::Rect crop = cv::boundingRect(probable_f);
  crop = cv::Rect(crop.x - rim, crop.y - rim, crop.width + 2 * rim, crop.height + 2 * rim) &
         image_rect;
  if (crop.width < 8 || crop.height < 8) return cv::Mat();

  const double scale = std::min(
      1.0, options.working_side_px / static_cast<double>(std::min(crop.width, crop.height)));
  const cv::Size small_size(std::max(8, static_cast<int>(std::lround(crop.width * scale))),
                            std::max(8, static_cast<int>(std::lround(crop.height * scale))));
  const double sx = small_size.width / static_cast<double>(crop.width);
  const double sy = small_size.height / static_cast<double>(crop.height);
  cv::Mat small;
  cv::resize(bgr(crop), small, small_size, 0, 0, cv::INTER_AREA);

  cv::Mat seeds(small_size, CV_8U, cv::Scalar(cv::GC_BGD));
  cv::fillConvexPoly(seeds, Rounded(ToCrop(probable, crop.tl(), sx, sy)), cv::Scalar(cv::GC_PR_BGD),
                     cv::LINE_8);
  FillInscribedEllipse(seeds, ToCrop(head_guess, crop.tl(), sx, sy), frame, cv::GC_PR_FGD);
  // Sure head: the landmarks' hull, eroded so that the outermost landmarks
  // (jaw contour and nose tip lie on the outline of a turned head) and the
  // air the hull spans under the nose of a profile stay undecided.
  cv::Mat sure_head = cv::Mat::zeros(small_size, CV_8U);
  cv::fillConvexPoly(sure_head, Rounded(ToCrop(hull, crop.tl(), sx, sy)), cv::Scalar(255),
                     cv::LINE_8);
  // Doubtful landmarks (a profile cascade's or a neighbouring view's box) can
  // lie off the head: the less confident, the deeper inside the sure head.
  double confidence = 0;
  for (const auto& point : landmarks.points) {
    if (point && point->xy.allFinite()) confidence += std::clamp(point->confidence, 0.0, 1.0);
  }
  confidence /= points.size();
  const double erosion_fraction = 0.08 + 0.3 * (1.0 - confidence);
  const int erosion =
      std::max(2, static_cast<int>(std::lround(erosion_fraction * s * std::min(sx, sy))));
  cv::erode(
      sure_head, sure_head,
      cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * erosion + 1, 2 * erosion + 1)));
  // The photo's border is background: a head cut off by the frame has no
  // usable outline there, and without this a backdrop whose shade drifts
  // towards a corner can join the head where the probable region reaches it.
  const int border = 2;
  if (crop.x == 0) seeds.colRange(0, border).setTo(cv::Scalar(cv::GC_BGD));
  if (crop.y == 0) seeds.rowRange(0, border).setTo(cv::Scalar(cv::GC_BGD));
  if (crop.br().x == bgr.cols) {
    seeds.colRange(small_size.width - border, small_size.width).setTo(cv::Scalar(cv::GC_BGD));
  }
  if (crop.br().y == bgr.rows) {
    seeds.rowRange(small_size.height - border, small_size.height).setTo(cv::Scalar(cv::GC_BGD));
  }
  seeds.setTo(cv::Scalar(cv::GC_FGD), sure_head);
  const int num_background = CountLabel(seeds, cv::GC_BGD) + CountLabel(seeds, cv::GC_PR_BGD);
  const int num_head = CountLabel(seeds, cv::GC_FGD) + CountLabel(seeds, cv::GC_PR_FGD);
  if (num_background < kMinSeedPixels || num_head < kMinSeedPixels ||
      cv::countNonZero(sure_head) == 0) {
    return cv::Mat();
  }
  // The deepest sure-head pixel: inside the head at either resolution.
  cv::Mat depth;
  cv::distanceTransform(sure_head, depth, cv::DIST_L2, 3);
  cv::Point small_seed;
  cv::minMaxLoc(depth, nullptr, nullptr, nullptr, &small_seed);

  // GrabCut seeds its colour models by k-means++ from OpenCV's (thread-local)
  // RNG: a fixed state makes the mask a function of the photo alone.
  const FixedRngState fixed_rng;
  cv::Mat background_model, head_model;
  cv::grabCut(small, seeds, cv::Rect(), background_model, head_model, options.iterations,
              cv::GC_INIT_WITH_MASK);
  cv::Mat small_head = (seeds & 1) * 255;  // GC_FGD and GC_PR_FGD are odd
  small_head = KeepSeedRegion(small_head, small_seed);
  if (RunsAlongSeeds(small_head, sure_head, seeds == cv::GC_BGD, frame, crop.tl(), sx, sy)) {
    return cv::Mat();
  }

  // Refinement: the upsampled outline, then the cut again inside a band
  // around it (one working pixel plus band_px either side) with the colour
  // models frozen; inside the band is sure head, outside sure background.
  // It runs at half the photo's resolution when the head is large: the cut
  // costs per pixel of its bounding box (~0.1 s for a 430x490 px head), and
  // the outline, upsampled linearly, stays within ~0.5 px.
  const double refine_scale =
      std::min(crop.width, crop.height) > 4 * options.working_side_px ? 0.5 : 1.0;
  cv::Mat crop_image;
  if (refine_scale < 1.0) {
    cv::resize(bgr(crop), crop_image, cv::Size(), refine_scale, refine_scale, cv::INTER_AREA);
  } else {
    crop_image = bgr(crop);
  }
  const double rx = crop_image.cols / static_cast<double>(crop.width);
  const double ry = crop_image.rows / static_cast<double>(crop.height);
  cv::Mat coarse;
  cv::resize(small_head, coarse, crop_image.size(), 0, 0, cv::INTER_LINEAR);
  coarse = coarse > 127;
  const int band = static_cast<int>(std::ceil(std::max(rx / sx, ry / sy))) +
                   std::max(1, static_cast<int>(std::lround(options.band_px * std::min(rx, ry))));
  const cv::Mat kernel =
      cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * band + 1, 2 * band + 1));
  cv::Mat inner, outer;
  cv::erode(coarse, inner, kernel);
  cv::dilate(coarse, outer, kernel);
  cv::Rect refine = cv::boundingRect(outer);
  if (refine.empty()) return cv::Mat();
  refine = cv::Rect(refine.x - 1, refine.y - 1, refine.width + 2, refine.height + 2) &
           cv::Rect(0, 0, crop_image.cols, crop_image.rows);
  cv::Mat labels(refine.size(), CV_8U, cv::Scalar(cv::GC_BGD));
  labels.setTo(cv::Scalar(cv::GC_PR_BGD), outer(refine));
  labels.setTo(cv::Scalar(cv::GC_PR_FGD), coarse(refine));
  labels.setTo(cv::Scalar(cv::GC_FGD), inner(refine));
  cv::grabCut(crop_image(refine), labels, cv::Rect(), background_model, head_model, 1,
              cv::GC_EVAL_FREEZE_MODEL);
  cv::Mat refined = cv::Mat::zeros(crop_image.size(), CV_8U);
  refined(refine).setTo(cv::Scalar(255), labels & 1);  // GC_FGD and GC_PR_FGD are odd
  cv::Mat fine;
  if (refine_scale < 1.0) {
    cv::resize(refined, fine, crop.size(), 0, 0, cv::INTER_LINEAR);
    fine = fine > 127;
  } else {
    fine = refined;
  }
  const cv::Point seed(static_cast<int>((small_seed.x + 0.5) / sx),
                       static_cast<int>((small_seed.y + 0.5) / sy));
  cv::Mat mask = cv::Mat::zeros(bgr.size(), CV_8U);
  KeepSeedRegion(fine, seed).copyTo(mask(crop));
  return mask;
}

void DrawMaskOutline(cv::Mat& image, const cv::Mat& mask, const cv::Scalar& colour, int thickness) {
  if (mask.empty()) return;
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(mask, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  cv::drawContours(image, contours, -1, colour, thickness, cv::LINE_AA);
}

}  // namespace headfit
