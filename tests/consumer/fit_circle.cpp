// Fits a circle (centre, radius) to noisy samples with the installed ukmd autodiff engine and
// Adam; exits non-zero unless the known circle is recovered.
#include <cmath>
#include <cstdio>
#include <vector>

#include <ukmd/autodiff/ops.h>
#include <ukmd/autodiff/optim.h>
#include <ukmd/engine/rng.h>

int main() {
  using namespace ukmd;
  const double cx = 0.7, cy = -0.4, r = 1.3;
  const int n = 200;
  Rng rng(42);
  std::vector<float> xs(n), ys(n);
  for (int i = 0; i < n; ++i) {
    const double t = rng.uniform(0, 6.283185307179586);
    xs[i] = float(cx + r * std::cos(t) + 0.01 * rng.normal());
    ys[i] = float(cy + r * std::sin(t) + 0.01 * rng.normal());
  }
  ad::Parameter<float> centre_x("cx", {1}), centre_y("cy", {1}), radius("r", {1}, 1.0f);
  ad::Adam<float> opt({{{&centre_x, &centre_y, &radius}, 0.05}});
  ad::Tape<float> tape;
  const std::vector<float> ones(n, 1.0f / n);
  for (int step = 0; step < 600; ++step) {
    tape.clear();
    opt.zero_grad();
    auto dx = tape.constant({n}, xs.data()) - tape.param(centre_x);
    auto dy = tape.constant({n}, ys.data()) - tape.param(centre_y);
    auto resid = ad::sqrt(dx * dx + dy * dy) - tape.param(radius);
    tape.backward(ad::square(resid), ones.data());  // mean squared residual
    opt.step();
  }
  std::printf("centre (%.3f, %.3f) radius %.3f; truth (%.3f, %.3f) %.3f\n", centre_x.value[0], centre_y.value[0],
              radius.value[0], cx, cy, r);
  const bool ok = std::abs(centre_x.value[0] - cx) < 0.02 && std::abs(centre_y.value[0] - cy) < 0.02 &&
                  std::abs(radius.value[0] - r) < 0.02;
  return ok ? 0 : 1;
}
