// The synthetic world that sim:// renders: a closed, axis-aligned box of realistic lab size (a
// room, or a long corridor) whose six inner faces carry a procedural grey texture — floor and
// ceiling tiles, posters, doors, multi-scale value noise and checkerboards — rich enough for
// feature matching between views at different poses.
//
// World frame (mm): z up, origin at the default camera centre, 1.2 m above the floor and off the
// room's centre (so that no view is symmetric). The same (kind, seed) always builds the same
// world, byte for byte, on every machine: the generator uses its own hash, no std distributions.
// The checkerboards' places depend only on the kind (tests use them as ground truth); the seed
// changes the random texture, the posters and the tiles.
//
// Faces: each face is a plane x, y or z = const; its texture is addressed by two in-plane world
// coordinates (a, b): (y, z) on the x walls, (x, z) on the y walls, (x, y) on floor and ceiling.
// A texel (i, j) covers a in [min_a + i s, min_a + (i + 1) s), b likewise, s = kTexelMm, and its
// value is the texture's value at the texel centre; Sample() interpolates bilinearly between
// texel centres.
//
// Threading: a Scene is immutable once built and safe to share between threads.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

namespace omnipolar::capture {

enum class SceneKind {
  kRoom,      // 8 m x 6 m x 3 m: x in [-3300, 4700], y in [-2600, 3400], z in [-1200, 1800]
  kCorridor,  // 20 m x 2.4 m x 2.7 m: x in [-4000, 16000], y in [-1150, 1250], z in [-1200, 1500]
};

// The faces of the box, each named by the plane it lies in.
enum class Face : int { kXMin = 0, kXMax = 1, kYMin = 2, kYMax = 3, kFloor = 4, kCeiling = 5 };
inline constexpr int kNumFaces = 6;

// The world axis (0 = x, 1 = y, 2 = z) normal to a face, and its two texture axes a and b.
int NormalAxis(Face face);
int AxisA(Face face);
int AxisB(Face face);

// A checkerboard painted on a face: squares_a x squares_b squares of square_mm, the corner of
// smallest (a, b) at origin_ab_mm; square (i, j) is dark when i + j is even. It has a white margin
// of one square all round.
struct Checkerboard {
  Face face = Face::kXMin;
  Eigen::Vector2d origin_ab_mm = Eigen::Vector2d::Zero();
  int squares_a = 0;
  int squares_b = 0;
  double square_mm = 0.0;
};

// One face's texture: width x height texels of kTexelMm, row-major with rows along b.
struct FaceTexture {
  int width = 0;                                        // texels along a
  int height = 0;                                       // texels along b
  Eigen::Vector2d min_ab_mm = Eigen::Vector2d::Zero();  // the face's corner of smallest (a, b)
  std::vector<std::uint8_t> texels;
};

class Scene {
 public:
  static constexpr double kTexelMm = 5.0;
  // The box of a kind of scene, without building it (see SceneKind).
  struct Bounds {
    Eigen::Vector3d min_mm;
    Eigen::Vector3d max_mm;
    bool Contains(const Eigen::Vector3d& p_mm) const;  // strictly inside
  };
  static Bounds BoundsOf(SceneKind kind);
  // Grey levels of the checkerboards (the rest of the texture spans roughly 15..245).
  static constexpr std::uint8_t kDarkSquare = 20;
  static constexpr std::uint8_t kBrightSquare = 235;

  // Builds the world (about 0.1 s: the textures are generated here). Never fails.
  Scene(SceneKind kind, std::uint64_t seed);

  SceneKind kind() const { return kind_; }
  std::uint64_t seed() const { return seed_; }
  const Eigen::Vector3d& min_mm() const { return min_mm_; }
  const Eigen::Vector3d& max_mm() const { return max_mm_; }
  // True when p lies strictly inside the box (where a camera may stand).
  bool Contains(const Eigen::Vector3d& p_mm) const;

  struct Hit {
    Face face = Face::kXMin;
    Eigen::Vector3d point_mm = Eigen::Vector3d::Zero();  // on the face, world frame
    Eigen::Vector2d ab_mm = Eigen::Vector2d::Zero();     // the same point in face coordinates
    double distance_mm = 0.0;                            // along the unit direction
  };
  // The face that the ray origin + s d (s > 0) meets first, in double precision: the reference
  // that the renderer's float kernel is tested against. False when the origin is not inside
  // the box or d is zero or not finite.
  bool Intersect(const Eigen::Vector3d& origin_mm, const Eigen::Vector3d& direction,
                 Hit* hit) const;

  // The world point with face coordinates (a, b) on a face.
  Eigen::Vector3d WorldPoint(Face face, double a_mm, double b_mm) const;
  // Corner (i, j) of a board's grid of squares, 0 <= i <= squares_a, 0 <= j <= squares_b.
  Eigen::Vector3d BoardCorner(const Checkerboard& board, int i, int j) const;

  // The texture's grey level at (a, b), bilinear between texel centres, clamped at the edges.
  float Sample(Face face, double a_mm, double b_mm) const;
  const FaceTexture& texture(Face face) const { return textures_[static_cast<int>(face)]; }
  const std::vector<Checkerboard>& boards() const { return boards_; }

 private:
  void Paint(Face face);

  SceneKind kind_;
  std::uint64_t seed_;
  Eigen::Vector3d min_mm_;
  Eigen::Vector3d max_mm_;
  std::vector<Checkerboard> boards_;
  std::array<FaceTexture, kNumFaces> textures_;
};

}  // namespace omnipolar::capture
