// Image formation for the simulated camera: pins as shaded boxes (painter's order), the ball
// ray-cast with 3x3 supersampling, then optics blur, exposure, white balance, gradient, noise.
#include "pinarray/tracker/renderer.hpp"

#include <algorithm>  // std::sort, std::max, std::min
#include <cmath>      // std::sqrt, std::pow, std::lround
#include <utility>    // std::move

#include <opencv2/imgproc.hpp>  // cv::fillConvexPoly, cv::GaussianBlur

namespace pinarray::tracker {

namespace {

struct Face {
  double depth;  // distance from the camera; drawn far to near
  int kind;      // 0 polygon, 1 ball
  cv::Vec3d corner[4];
  cv::Vec3d normal;
};

// Image polygon with 4 fractional bits, as cv::fillConvexPoly takes it.
constexpr int kShift = 4;
cv::Point fixed(const cv::Point2d& p) {
  return {static_cast<int>(std::lround(p.x * (1 << kShift))),
          static_cast<int>(std::lround(p.y * (1 << kShift)))};
}

}  // namespace

Renderer::Renderer(ArrayGeometry g, BallSpec b, CameraModel cam)
    : g_(std::move(g)), b_(std::move(b)), cam_(std::move(cam)) {}

cv::Mat Renderer::render(const SceneState& s, const Lighting& l, cv::RNG& rng,
                         RenderTruth* truth) const {
  const cv::Vec3d L = cv::normalize(l.light_dir);
  const double amb = l.ambient;
  auto shade = [&](const cv::Vec3d& albedo, const cv::Vec3d& n) {
    double k = amb + (1.0 - amb) * std::max(0.0, n.dot(L));
    return albedo * k;
  };
  // Buffers are kept between frames: allocating 4 MB images per frame costs more in page
  // faults than drawing them.
  img_.create(cam_.size, CV_32FC3);
  img_.setTo(cv::Scalar(table_albedo[0], table_albedo[1], table_albedo[2]));  // under the array
  cv::Mat& img = img_;

  // The array's base plate, seen through the gaps between covers.
  {
    double h = 0.5 * g_.pitch_m;
    cv::Vec3d q[4] = {{-h, -h, 0},
                      {g_.width_m() + h, -h, 0},
                      {g_.width_m() + h, g_.height_m() + h, 0},
                      {-h, g_.height_m() + h, 0}};
    std::vector<cv::Point> poly;
    for (auto& p : q) {
      cv::Point2d px;
      if (cam_.project(p, &px)) poly.push_back(fixed(px));
    }
    if (poly.size() == 4) {
      cv::Vec3d c = shade(base_albedo, {0, 0, 1});
      cv::fillConvexPoly(img, poly, cv::Scalar(c[0], c[1], c[2]), cv::LINE_8, kShift);
    }
  }

  std::vector<Face> faces;
  faces.reserve(static_cast<size_t>(g_.rows * g_.cols) * 3 + 1);
  const double hc = 0.5 * g_.cover_m;
  for (int r = 0; r < g_.rows; ++r) {
    for (int c = 0; c < g_.cols; ++c) {
      size_t n = static_cast<size_t>(r * g_.cols + c);
      double z = (n < s.heights.size() ? s.heights[n] : g_.level) * g_.stroke_m;
      double x = c * g_.pitch_m, y = r * g_.pitch_m;
      Face top{0,
               0,
               {{x - hc, y - hc, z}, {x + hc, y - hc, z}, {x + hc, y + hc, z}, {x - hc, y + hc, z}},
               {0, 0, 1}};
      top.depth = cv::norm(cv::Vec3d{x, y, z} - cam_.C);
      faces.push_back(top);
      // Side faces that look towards the camera.
      const cv::Vec3d nrm[4] = {{0, -1, 0}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0}};
      for (int k = 0; k < 4; ++k) {
        const cv::Vec3d& a = top.corner[k];
        const cv::Vec3d& b = top.corner[(k + 1) % 4];
        cv::Vec3d mid = 0.5 * (a + b) + cv::Vec3d{0, 0, -0.5 * z};
        if (nrm[k].dot(cam_.C - mid) <= 0) continue;
        Face f{cv::norm(mid - cam_.C), 0, {a, b, {b[0], b[1], 0}, {a[0], a[1], 0}}, nrm[k]};
        faces.push_back(f);
      }
    }
  }
  if (s.ball) {
    Face f{cv::norm(s.ball_centre_m - cam_.C) - b_.radius_m, 1, {}, {}};
    faces.push_back(f);
  }
  std::sort(faces.begin(), faces.end(),
            [](const Face& a, const Face& b) { return a.depth > b.depth; });

  bool distractors_drawn = false;
  // Distractors lie on the covers: drawn just before the ball so that the ball can cover them.
  auto draw_distractors = [&]() {
    if (distractors_drawn) return;
    distractors_drawn = true;
    for (const auto& d : s.distractors) {
      std::vector<cv::Point> poly;
      for (const auto& p : d) poly.push_back(fixed(p));
      cv::Vec3d c = shade(ball_albedo, {0, 0, 1});
      cv::fillPoly(img, std::vector<std::vector<cv::Point>>{poly}, cv::Scalar(c[0], c[1], c[2]),
                   cv::LINE_8, kShift);
    }
  };
  RenderTruth t;
  const double R = b_.radius_m;
  for (const Face& f : faces) {
    if (f.kind == 0) {
      std::vector<cv::Point> poly;
      for (const auto& p : f.corner) {
        cv::Point2d px;
        if (!cam_.project(p, &px)) break;
        poly.push_back(fixed(px));
      }
      if (poly.size() != 4) continue;
      cv::Vec3d c = shade(cover_albedo, f.normal);
      if (f.normal[2] < 0.5) c *= 0.85;  // the covers' sides are rougher and darker
      cv::fillConvexPoly(img, poly, cv::Scalar(c[0], c[1], c[2]), cv::LINE_8, kShift);
      continue;
    }
    draw_distractors();
    // The ball, ray-cast with 3x3 samples per pixel for exact partial coverage at its rim.
    const cv::Vec3d P = s.ball_centre_m;
    double rad_px = 0;
    if (!cam_.sphere_silhouette_centre(P, R, &t.centre_px, &rad_px)) continue;
    cam_.project(P, &t.projected_px);
    t.radius_px = rad_px;
    t.ball_in_image = t.centre_px.x >= 0 && t.centre_px.y >= 0 && t.centre_px.x < cam_.size.width &&
                      t.centre_px.y < cam_.size.height;
    int m = static_cast<int>(rad_px * 1.3) + 3;
    int u0 = std::max(0, static_cast<int>(t.centre_px.x) - m);
    int u1 = std::min(cam_.size.width - 1, static_cast<int>(t.centre_px.x) + m);
    int v0 = std::max(0, static_cast<int>(t.centre_px.y) - m);
    int v1 = std::min(cam_.size.height - 1, static_cast<int>(t.centre_px.y) + m);
    const cv::Vec3d oc = cam_.C - P;
    const double oc2 = oc.dot(oc) - R * R;
    // One ray: hit -> shaded colour. The highlight is Phong (exponent 40).
    auto sample = [&](double u, double v, cv::Vec3d* col) {
      cv::Vec3d d = cam_.ray(u, v);
      double bq = d.dot(oc);
      double disc = bq * bq - oc2;
      if (disc < 0) return false;
      double tt = -bq - std::sqrt(disc);
      if (tt <= 0) return false;
      cv::Vec3d n = (cam_.C + tt * d - P) / R;
      cv::Vec3d c = shade(ball_albedo, n);
      double sp = (2.0 * n.dot(L) * n - L).dot(-d);
      if (sp > 0.75) c += cv::Vec3d::all(l.specular * std::pow(sp, 40.0));
      *col = c;
      return true;
    };
    // Pixels well inside or outside the image ellipse take one sample; near the rim 3x3, so the
    // rim's partial coverage (what sub-pixel detection depends on) is exact to 1/9.
    const double in_r = 0.9 * rad_px - 1.5, out_r = 1.15 * rad_px + 2.0;
    for (int v = v0; v <= v1; ++v) {
      auto* row = img.ptr<cv::Vec3f>(v);
      for (int u = u0; u <= u1; ++u) {
        double dc = std::hypot(u - t.centre_px.x, v - t.centre_px.y);
        if (dc > out_r) continue;
        cv::Vec3d sum{0, 0, 0}, col;
        int hits = 0, samples = 1;
        if (dc < in_r) {
          if (sample(u, v, &col)) {
            sum = col;
            hits = 1;
          }
        } else {
          samples = 9;
          for (int sy = -1; sy <= 1; ++sy)
            for (int sx = -1; sx <= 1; ++sx)
              if (sample(u + sx / 3.0, v + sy / 3.0, &col)) {
                sum += col;
                ++hits;
              }
        }
        if (hits == 0) continue;
        cv::Vec3f& px = row[u];
        cv::Vec3d bg{px[0], px[1], px[2]};
        cv::Vec3d out = (sum + (samples - hits) * bg) / static_cast<double>(samples);
        px = cv::Vec3f(static_cast<float>(out[0]), static_cast<float>(out[1]),
                       static_cast<float>(out[2]));
      }
    }
  }
  draw_distractors();
  for (const auto& o : s.occluders) {
    std::vector<cv::Point> poly;
    for (const auto& p : o.polygon) poly.push_back(fixed(p));
    cv::fillPoly(img, std::vector<std::vector<cv::Point>>{poly},
                 cv::Scalar(o.bgr[0] / 255.0, o.bgr[1] / 255.0, o.bgr[2] / 255.0), cv::LINE_8,
                 kShift);
  }

  if (l.blur_sigma > 0) cv::GaussianBlur(img, img, cv::Size(0, 0), l.blur_sigma);
  // Exposure, white balance and a brightness gradient across the image, then sensor noise.
  const int W = cam_.size.width, H = cam_.size.height;
  const double cu = 0.5 * W, cv_ = 0.5 * H;
  const cv::Vec4d key{l.gradient, l.gradient_angle, l.tint[0] + 10 * l.tint[1], l.tint[2]};
  if (g3_.size() != cam_.size || key != g3_key_) {
    const double k = 0.5 * l.gradient / cu;
    cv::Mat ru(1, W, CV_32F), rv(H, 1, CV_32F);
    for (int u = 0; u < W; ++u)
      ru.at<float>(u) = static_cast<float>(k * (u - cu) * std::cos(l.gradient_angle));
    for (int v = 0; v < H; ++v)
      rv.at<float>(v) = static_cast<float>(k * (v - cv_) * std::sin(l.gradient_angle));
    cv::Mat gm = cv::repeat(ru, H, 1) + cv::repeat(rv, 1, W) + 1.0;
    std::vector<cv::Mat> ch(3);
    for (int c = 0; c < 3; ++c) ch[static_cast<size_t>(c)] = gm * (255.0 * l.tint[c]);
    cv::merge(ch, g3_);
    g3_key_ = key;
  }
  cv::multiply(img, g3_, img);
  if (l.noise_sigma > 0) {
    // Unit-normal noise drawn once; each frame takes a crop at a random offset (4096 different
    // fields), which keeps a 640x480 frame's noise at a fraction of a millisecond.
    constexpr int kPad = 64;
    if (noise_pool_.rows != H + kPad || noise_pool_.cols != W + kPad) {
      noise_pool_.create(H + kPad, W + kPad, CV_32FC3);
      cv::RNG pool_rng(0x6e6f697365);
      pool_rng.fill(noise_pool_, cv::RNG::NORMAL, 0.0, 1.0);
    }
    int ox = rng.uniform(0, kPad), oy = rng.uniform(0, kPad);
    cv::scaleAdd(noise_pool_(cv::Rect(ox, oy, W, H)), l.noise_sigma / std::max(1e-3, l.gain), img,
                 img);
  }
  cv::Mat out;
  img.convertTo(out, CV_8UC3, l.gain);  // exposure; saturating
  if (truth) *truth = t;
  return out;
}

}  // namespace pinarray::tracker
