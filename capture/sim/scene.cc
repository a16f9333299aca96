#include "capture/sim/scene.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <thread>

namespace omnipolar::capture {
namespace {

// splitmix64's finaliser: a well-mixed 64-bit hash, the same on every platform.
std::uint64_t Mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

std::uint64_t Hash(std::uint64_t seed, std::uint64_t a, std::uint64_t b = 0, std::uint64_t c = 0) {
  return Mix(Mix(Mix(seed ^ Mix(a)) ^ b) ^ Mix(c + 0x51ed27));
}

// Uniform in [0, 1) from a hash.
double Unit(std::uint64_t h) { return static_cast<double>(h >> 11) * 0x1.0p-53; }

// A small deterministic generator for the placement of posters, tiles and doors.
class Random {
 public:
  explicit Random(std::uint64_t seed) : state_(seed) {}
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Unit(Next()); }
  int Int(int lo, int hi) {
    return lo + static_cast<int>(Next() % static_cast<std::uint64_t>(hi - lo + 1));
  }

 private:
  std::uint64_t Next() { return Mix(state_++); }
  std::uint64_t state_;
};

// Fixed per kind so that tests know where they are. Every origin and square is a multiple of
// the texel, so each texel lies wholly inside one square and the edges need no antialiasing.
std::vector<Checkerboard> BoardsOf(SceneKind kind) {
  using F = Face;
  if (kind == SceneKind::kCorridor) {
    return {
        {F::kYMax, {600.0, -400.0}, 9, 6, 100.0},   {F::kYMax, {5000.0, -400.0}, 8, 6, 100.0},
        {F::kYMin, {-1500.0, -400.0}, 8, 6, 100.0}, {F::kYMin, {3000.0, -450.0}, 7, 5, 120.0},
        {F::kXMax, {-700.0, -700.0}, 10, 8, 150.0}, {F::kXMin, {-600.0, -600.0}, 8, 6, 150.0},
        {F::kFloor, {800.0, -450.0}, 12, 6, 150.0},
    };
  }
  return {
      {F::kXMax, {-300.0, -500.0}, 9, 7, 100.0},  {F::kXMin, {200.0, -400.0}, 8, 6, 80.0},
      {F::kYMax, {-800.0, -600.0}, 10, 7, 100.0}, {F::kYMin, {500.0, -450.0}, 7, 5, 120.0},
      {F::kFloor, {700.0, -1800.0}, 8, 8, 150.0}, {F::kCeiling, {-1000.0, -600.0}, 8, 6, 150.0},
  };
}

// A float canvas over one face, in texels, with rectangle painting in face millimetres.
class Canvas {
 public:
  Canvas(const FaceTexture& texture)
      : width_(texture.width),
        height_(texture.height),
        min_(texture.min_ab_mm),
        values_(static_cast<std::size_t>(width_) * height_, 0.0f) {}

  float& at(int i, int j) { return values_[static_cast<std::size_t>(j) * width_ + i]; }
  int width() const { return width_; }
  int height() const { return height_; }

  // Applies f(value, i, j) to every texel whose centre lies in [a0, a1) x [b0, b1) (mm).
  template <typename F>
  void Rect(double a0, double b0, double a1, double b1, F&& f) {
    const int i0 =
        std::max(0, static_cast<int>(std::ceil((a0 - min_.x()) / Scene::kTexelMm - 0.5)));
    const int j0 =
        std::max(0, static_cast<int>(std::ceil((b0 - min_.y()) / Scene::kTexelMm - 0.5)));
    const int i1 =
        std::min(width_, static_cast<int>(std::ceil((a1 - min_.x()) / Scene::kTexelMm - 0.5)));
    const int j1 =
        std::min(height_, static_cast<int>(std::ceil((b1 - min_.y()) / Scene::kTexelMm - 0.5)));
    for (int j = j0; j < j1; ++j) {
      for (int i = i0; i < i1; ++i) at(i, j) = f(at(i, j), i, j);
    }
  }

  void Fill(double a0, double b0, double a1, double b1, float level) {
    Rect(a0, b0, a1, b1, [level](float, int, int) { return level; });
  }

  // A rectangle's outline of the given width, drawn inside it.
  void Frame(double a0, double b0, double a1, double b1, double width_mm, float level) {
    Fill(a0, b0, a1, b0 + width_mm, level);
    Fill(a0, b1 - width_mm, a1, b1, level);
    Fill(a0, b0, a0 + width_mm, b1, level);
    Fill(a1 - width_mm, b0, a1, b1, level);
  }

  // A disc of radius r_mm about (a, b), its edge antialiased over one texel.
  void Disc(double a, double b, double r_mm, float level) {
    const double r_texels = r_mm / Scene::kTexelMm;
    const double ca = (a - min_.x()) / Scene::kTexelMm - 0.5,
                 cb = (b - min_.y()) / Scene::kTexelMm - 0.5;
    const int i0 = std::max(0, static_cast<int>(std::floor(ca - r_texels - 1)));
    const int i1 = std::min(width_ - 1, static_cast<int>(std::ceil(ca + r_texels + 1)));
    const int j0 = std::max(0, static_cast<int>(std::floor(cb - r_texels - 1)));
    const int j1 = std::min(height_ - 1, static_cast<int>(std::ceil(cb + r_texels + 1)));
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) {
        const double coverage = std::clamp(r_texels + 0.5 - std::hypot(i - ca, j - cb), 0.0, 1.0);
        at(i, j) += static_cast<float>(coverage) * (level - at(i, j));
      }
    }
  }

  void Store(std::vector<std::uint8_t>* out) const {
    out->resize(values_.size());
    for (std::size_t k = 0; k < values_.size(); ++k) {
      (*out)[k] = static_cast<std::uint8_t>(std::clamp(std::lround(values_[k]), 0L, 255L));
    }
  }

 private:
  int width_, height_;
  Eigen::Vector2d min_;
  std::vector<float> values_;
};

// Adds one octave of value noise (a lattice of random values every wavelength_mm, smoothstep
// interpolation) of the given amplitude. The lattice is tabulated first: hashing each texel's
// four corners would be five times slower than the whole rest of the generation.
void AddValueNoise(Canvas* canvas, std::uint64_t seed, double wavelength_mm, double amplitude) {
  const double cell_texels = wavelength_mm / Scene::kTexelMm;
  // A random phase per octave, so that the lattices of different octaves do not line up.
  const double phase_a = Unit(Hash(seed, 1)) * cell_texels;
  const double phase_b = Unit(Hash(seed, 2)) * cell_texels;
  const int cells_a = static_cast<int>(std::ceil((canvas->width() + phase_a) / cell_texels)) + 2;
  const int cells_b = static_cast<int>(std::ceil((canvas->height() + phase_b) / cell_texels)) + 2;
  std::vector<float> lattice(static_cast<std::size_t>(cells_a) * cells_b);
  for (int q = 0; q < cells_b; ++q) {
    for (int p = 0; p < cells_a; ++p) {
      lattice[static_cast<std::size_t>(q) * cells_a + p] =
          static_cast<float>(amplitude * (2.0 * Unit(Hash(seed, 3, p, q)) - 1.0));
    }
  }
  auto cell = [](double x, int* index, float* weight) {
    const double f = std::floor(x);
    const double w = x - f;
    *index = static_cast<int>(f);
    *weight = static_cast<float>(w * w * (3.0 - 2.0 * w));
  };
  std::vector<int> ia(canvas->width());
  std::vector<float> wa(canvas->width());
  for (int i = 0; i < canvas->width(); ++i) cell((i + 0.5 + phase_a) / cell_texels, &ia[i], &wa[i]);
  for (int j = 0; j < canvas->height(); ++j) {
    int jb;
    float wb;
    cell((j + 0.5 + phase_b) / cell_texels, &jb, &wb);
    const float* row0 = &lattice[static_cast<std::size_t>(jb) * cells_a];
    const float* row1 = row0 + cells_a;
    for (int i = 0; i < canvas->width(); ++i) {
      const int p = ia[i];
      const float top = row0[p] + wa[i] * (row0[p + 1] - row0[p]);
      const float bottom = row1[p] + wa[i] * (row1[p + 1] - row1[p]);
      canvas->at(i, j) += top + wb * (bottom - top);
    }
  }
}

}  // namespace

Scene::Bounds Scene::BoundsOf(SceneKind kind) {
  if (kind == SceneKind::kCorridor) {
    return {{-4000.0, -1150.0, -1200.0}, {16000.0, 1250.0, 1500.0}};
  }
  return {{-3300.0, -2600.0, -1200.0}, {4700.0, 3400.0, 1800.0}};
}

bool Scene::Bounds::Contains(const Eigen::Vector3d& p) const {
  return (p.array() > min_mm.array()).all() && (p.array() < max_mm.array()).all();
}

int NormalAxis(Face face) { return static_cast<int>(face) / 2; }
int AxisA(Face face) { return NormalAxis(face) == 0 ? 1 : 0; }
int AxisB(Face face) { return NormalAxis(face) == 2 ? 1 : 2; }

Scene::Scene(SceneKind kind, std::uint64_t seed) : kind_(kind), seed_(seed) {
  const Bounds box = BoundsOf(kind);
  min_mm_ = box.min_mm;
  max_mm_ = box.max_mm;
  boards_ = BoardsOf(kind);
  for (int f = 0; f < kNumFaces; ++f) {
    const Face face = static_cast<Face>(f);
    FaceTexture& texture = textures_[f];
    const int a = AxisA(face), b = AxisB(face);
    texture.min_ab_mm = {min_mm_[a], min_mm_[b]};
    texture.width = static_cast<int>(std::lround((max_mm_[a] - min_mm_[a]) / kTexelMm));
    texture.height = static_cast<int>(std::lround((max_mm_[b] - min_mm_[b]) / kTexelMm));
  }
  // The faces are independent: paint them on two threads (the machine this runs on has two
  // cores, and opening a sim camera should not take long).
  std::thread helper([this] {
    for (Face face : {Face::kFloor, Face::kXMin, Face::kYMin}) Paint(face);
  });
  for (Face face : {Face::kCeiling, Face::kXMax, Face::kYMax}) Paint(face);
  helper.join();
}

bool Scene::Contains(const Eigen::Vector3d& p) const {
  return Bounds{min_mm_, max_mm_}.Contains(p);
}

Eigen::Vector3d Scene::WorldPoint(Face face, double a_mm, double b_mm) const {
  Eigen::Vector3d p;
  const int n = NormalAxis(face);
  p[n] = static_cast<int>(face) % 2 == 0 ? min_mm_[n] : max_mm_[n];
  p[AxisA(face)] = a_mm;
  p[AxisB(face)] = b_mm;
  return p;
}

Eigen::Vector3d Scene::BoardCorner(const Checkerboard& board, int i, int j) const {
  return WorldPoint(board.face, board.origin_ab_mm.x() + i * board.square_mm,
                    board.origin_ab_mm.y() + j * board.square_mm);
}

bool Scene::Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& d, Hit* hit) const {
  if (!Contains(origin) || !d.allFinite() || !(d.squaredNorm() > 0.0)) return false;
  const Eigen::Vector3d u = d.normalized();
  double best = std::numeric_limits<double>::infinity();
  int best_axis = 0;
  for (int k = 0; k < 3; ++k) {
    if (u[k] == 0.0) continue;
    const double s = ((u[k] > 0.0 ? max_mm_[k] : min_mm_[k]) - origin[k]) / u[k];
    if (s < best) {
      best = s;
      best_axis = k;
    }
  }
  const Face face = static_cast<Face>(2 * best_axis + (u[best_axis] > 0.0 ? 1 : 0));
  hit->face = face;
  hit->distance_mm = best;
  hit->point_mm = origin + best * u;
  // Exactly on the plane, whatever rounding the product left.
  hit->point_mm[best_axis] = u[best_axis] > 0.0 ? max_mm_[best_axis] : min_mm_[best_axis];
  hit->ab_mm = {hit->point_mm[AxisA(face)], hit->point_mm[AxisB(face)]};
  return true;
}

float Scene::Sample(Face face, double a_mm, double b_mm) const {
  const FaceTexture& t = texture(face);
  const double fa = std::clamp((a_mm - t.min_ab_mm.x()) / kTexelMm - 0.5, 0.0, t.width - 1.0);
  const double fb = std::clamp((b_mm - t.min_ab_mm.y()) / kTexelMm - 0.5, 0.0, t.height - 1.0);
  const int i = std::min(static_cast<int>(fa), t.width - 2);
  const int j = std::min(static_cast<int>(fb), t.height - 2);
  const double wa = fa - i, wb = fb - j;
  const std::uint8_t* p = &t.texels[static_cast<std::size_t>(j) * t.width + i];
  const double top = p[0] + wa * (p[1] - p[0]);
  const double bottom = p[t.width] + wa * (p[t.width + 1] - p[t.width]);
  return static_cast<float>(top + wb * (bottom - top));
}

void Scene::Paint(Face face) {
  const int f = static_cast<int>(face);
  FaceTexture& texture = textures_[f];
  Canvas canvas(texture);
  const std::uint64_t face_seed = Hash(seed_, 100 + f, static_cast<std::uint64_t>(kind_));
  Random random(Hash(face_seed, 7));
  const double a_min = texture.min_ab_mm.x(), b_min = texture.min_ab_mm.y();
  const double a_max = a_min + texture.width * kTexelMm, b_max = b_min + texture.height * kTexelMm;

  // A base level per kind of surface (lit ceiling, mid walls, darker floor), then value noise
  // from 1.2 m down to 25 mm: the fine octaves give features at the scale of a few pixels,
  // the coarse ones make every part of the world look different from every other.
  const float base = face == Face::kFloor ? 105.0f : face == Face::kCeiling ? 165.0f : 135.0f;
  canvas.Rect(a_min, b_min, a_max, b_max, [base](float, int, int) { return base; });
  const double wavelengths_mm[] = {1200.0, 450.0, 170.0, 65.0, 25.0};
  const double amplitudes[] = {30.0, 28.0, 30.0, 32.0, 24.0};
  for (int o = 0; o < 5; ++o) {
    AddValueNoise(&canvas, Hash(face_seed, 200 + o), wavelengths_mm[o], amplitudes[o]);
  }

  if (face == Face::kFloor || face == Face::kCeiling) {
    // Tiles: a grout grid, each tile a little lighter or darker; some ceiling tiles are lamps.
    const double tile_mm =
        face == Face::kCeiling ? 600.0 : (kind_ == SceneKind::kRoom ? 500.0 : 400.0);
    const double grout_mm = face == Face::kCeiling ? 15.0 : 10.0;
    for (double a = a_min; a < a_max; a += tile_mm) {
      for (double b = b_min; b < b_max; b += tile_mm) {
        const float shift = static_cast<float>(random.Uniform(-22.0, 22.0));
        const bool lamp = face == Face::kCeiling && random.Uniform(0.0, 1.0) < 0.18;
        canvas.Rect(a, b, a + tile_mm, b + tile_mm,
                    [&](float v, int, int) { return lamp ? 250.0f : v + shift; });
        canvas.Frame(a, b, a + tile_mm, b + tile_mm, grout_mm * 0.5,
                     face == Face::kCeiling ? 95.0f : 55.0f);
      }
    }
  } else {
    // Walls: a skirting board, doors in the corridor, and posters of random size and shade
    // with a contrasting frame (their corners are what corner detectors like best).
    canvas.Rect(a_min, b_min, a_max, b_min + 100.0,
                [](float v, int, int) { return 60.0f + 0.5f * (v - 135.0f); });
    if (kind_ == SceneKind::kCorridor && (face == Face::kYMin || face == Face::kYMax)) {
      for (double a = a_min + 1300.0 + (face == Face::kYMin ? 1700.0 : 0.0); a + 1000.0 < a_max;
           a += 4200.0) {
        canvas.Rect(a, b_min, a + 950.0, b_min + 2050.0,
                    [](float v, int, int) { return 60.0f + 0.4f * (v - 135.0f); });
        canvas.Frame(a - 40.0, b_min, a + 990.0, b_min + 2090.0, 40.0, 215.0f);
        canvas.Fill(a + 780.0, b_min + 980.0, a + 900.0, b_min + 1020.0, 230.0f);  // the handle
      }
    }
    const double area_m2 = (a_max - a_min) * (b_max - b_min) * 1e-6;
    const int posters = static_cast<int>(area_m2 / 2.0);
    for (int k = 0; k < posters; ++k) {
      const double w = random.Uniform(180.0, 900.0), h = random.Uniform(180.0, 700.0);
      const double a = random.Uniform(a_min, a_max - w),
                   b = random.Uniform(b_min + 200.0, b_max - h);
      const float level = static_cast<float>(random.Uniform(15.0, 240.0));
      const float frame = level > 128.0f ? 25.0f : 225.0f;
      canvas.Rect(a, b, a + w, b + h,
                  [&](float v, int, int) { return level + 0.6f * (v - 135.0f); });
      canvas.Frame(a, b, a + w, b + h, random.Uniform(8.0, 30.0), frame);
    }
  }

  // Speckles: dark and bright spots of 1.5 to 7 cm, the well-localised blobs that detectors
  // and descriptors find again from another viewpoint.
  {
    const int spots = static_cast<int>((a_max - a_min) * (b_max - b_min) * 1e-6 * 14.0);
    for (int k = 0; k < spots; ++k) {
      const double a = random.Uniform(a_min, a_max), b = random.Uniform(b_min, b_max);
      const double r = random.Uniform(8.0, 35.0);
      const bool dark = random.Uniform(0.0, 1.0) < 0.5;
      canvas.Disc(
          a, b, r,
          static_cast<float>(dark ? random.Uniform(25.0, 75.0) : random.Uniform(185.0, 235.0)));
    }
  }

  for (const Checkerboard& board : boards_) {
    if (board.face != face) continue;
    const double s = board.square_mm;
    const double a0 = board.origin_ab_mm.x(), b0 = board.origin_ab_mm.y();
    canvas.Fill(a0 - s, b0 - s, a0 + (board.squares_a + 1) * s, b0 + (board.squares_b + 1) * s,
                kBrightSquare);
    for (int i = 0; i < board.squares_a; ++i) {
      for (int j = 0; j < board.squares_b; ++j) {
        if ((i + j) % 2 == 0) {
          canvas.Fill(a0 + i * s, b0 + j * s, a0 + (i + 1) * s, b0 + (j + 1) * s, kDarkSquare);
        }
      }
    }
  }
  canvas.Store(&texture.texels);
}

}  // namespace omnipolar::capture
