// A consumer built with no architecture flags at all, against a library built with
// -march=native: Eigen objects cross the boundary both ways (the library allocates, the
// consumer resizes and frees, and the reverse), then a rigid registration by Chamfer + Adam +
// quaternion ops. Exits non-zero unless the rotation is recovered to under 0.01 degrees.
#include <cmath>
#include <cstdio>
#include <vector>

#include <Eigen/Geometry>

#include <ukmd/autodiff/ops.h>
#include <ukmd/autodiff/optim.h>
#include <ukmd/engine/box.h>
#include <ukmd/engine/chamfer.h>
#include <ukmd/engine/mesh.h>
#include <ukmd/engine/rng.h>
#include <ukmd/engine/sampling.h>

namespace {

// A closed box mesh of half-extents (a, b, c), made in the consumer.
ukmd::Mesh box_mesh(float a, float b, float c) {
  ukmd::Mesh m;
  m.V.resize(8, 3);
  for (int i = 0; i < 8; ++i) m.V.row(i) << (i & 1 ? a : -a), (i & 2 ? b : -b), (i & 4 ? c : -c);
  m.F.resize(12, 3);
  m.F << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5;
  return m;
}

}  // namespace

int main() {
  using namespace ukmd;
  Rng rng(7);
  Mesh mesh = box_mesh(0.5f, 0.3f, 0.2f);     // allocated here, read there
  Points P = sample_surface(mesh, 500, rng);  // allocated there, resized and freed here
  const Box box = min_volume_box(P);
  P.conservativeResize(P.rows() + 100, 3);
  P.bottomRows(100).setZero();
  P.conservativeResize(500, 3);
  ChamferResult self = chamfer(P, P);  // vectors allocated there, freed here
  std::printf("box half-extents (%.3f, %.3f, %.3f), self-chamfer %g\n", box.z.x(), box.z.y(), box.z.z(),
              double(self.value[0]));
  if (self.value[0] != 0.0f) return 1;

  // Y = R P + t with R 25 degrees about a generic axis; fit q, t from the identity.
  const Eigen::Vector3f axis = Eigen::Vector3f(0.3f, 1.0f, 0.2f).normalized();
  const float angle = 25.0f * 3.14159265f / 180.0f;
  const Eigen::Matrix3f R = Eigen::AngleAxisf(angle, axis).toRotationMatrix();
  const Eigen::RowVector3f t(0.05f, -0.02f, 0.03f);
  Points Y = (P * R.transpose()).rowwise() + t;

  ad::Parameter<float> q("q", {4}), tr("t", {3});
  q.value[0] = 1.0f;
  ad::Adam<float> opt({&q, &tr}, 0.01);
  ad::Tape<float> tape;
  const auto Pv = tape.constant({500, 3}, P.data()), Yv = tape.constant({500, 3}, Y.data());
  tape.keep();  // the two clouds are recorded once and survive every clear()
  for (int step = 0; step < 1500; ++step) {
    if (step == 800) opt.set_lr(0, 0.002);
    if (step == 1200) opt.set_lr(0, 0.0004);
    tape.clear();
    opt.zero_grad();
    auto X = ad::rotate_points(Pv, ad::quat_to_matrix(tape.param(q)));
    X = X + ad::reshape(tape.param(tr), {1, 3});
    tape.backward(ad::chamfer(X, Yv));
    opt.step();
  }
  const Eigen::Quaternionf qf(q.value[0], q.value[1], q.value[2], q.value[3]);
  const Eigen::Matrix3f Rf = qf.normalized().toRotationMatrix();
  const double err = Eigen::AngleAxisf(Rf * R.transpose()).angle() * 180.0 / 3.141592653589793;
  std::printf("rigid registration: rotation error %.5f degrees, translation (%.4f, %.4f, %.4f)\n", err, tr.value[0],
              tr.value[1], tr.value[2]);
  return err < 0.01 ? 0 : 1;
}
