// Projects a point with the paper's camera and prints the pixel: proof that the installed
// headers and library link from outside the project.
#include <geometry/camera.h>

#include <cstdio>

int main() {
  Eigen::Matrix3d K;
  K << 1300, 0, 511.5, 0, 1300, 511.5, 0, 0, 1;
  const omnipolar::HyperbolicCamera cam(28.1, 23.4, K);
  Eigen::Vector2d u;
  if (!cam.Project(Eigen::Vector3d(0.0, 0.0, -1000.0), &u)) return 1;
  std::printf("%.6f %.6f\n", u.x(), u.y());
  return 0;
}
