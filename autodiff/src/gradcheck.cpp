#include "ukmd/autodiff/gradcheck.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>

#include "ukmd/engine/rng.h"

namespace ukmd::ad {
namespace {

// Builds the graph on a cleared tape and returns y.
Var<double> build(Tape<double>& t, const GradFunction& f, const std::vector<GradInput>& in,
                  std::vector<Var<double>>& leaves) {
  t.clear();
  leaves.clear();
  for (const GradInput& g : in)
    leaves.push_back(g.needs_grad ? t.leaf(g.shape, g.value.data()) : t.constant(g.shape, g.value.data()));
  return f(t, leaves);
}

double weighted(const Var<double>& y, const std::vector<double>& w) {
  double s = 0;
  for (int64_t i = 0; i < y.numel(); ++i) s += w[i] * y.data()[i];
  return s;
}

}  // namespace

GradCheckResult grad_check(const GradFunction& f, const std::vector<GradInput>& inputs, const GradCheckOptions& opt) {
  GradCheckResult res;
  for (size_t k = 0; k < inputs.size(); ++k)
    if (static_cast<int64_t>(inputs[k].value.size()) != inputs[k].shape.numel()) {
      res.ok = false;
      res.message = "input " + std::to_string(k) + " has a value count unlike its shape";
      return res;
    }
  Tape<double> t;
  std::vector<Var<double>> leaves;
  Var<double> y = build(t, f, inputs, leaves);
  res.ops = t.op_names();

  Rng rng(opt.seed);
  std::vector<double> w(y.numel());
  for (double& v : w) {  // two draws in a fixed order (the operands of * are unsequenced)
    const double sign = rng.uniform() < 0.5 ? -1.0 : 1.0;
    v = sign * rng.uniform(0.5, 1.5);
  }
  t.backward(y, w.data());
  std::vector<std::vector<double>> analytic(inputs.size());
  for (size_t k = 0; k < inputs.size(); ++k)
    if (inputs[k].needs_grad) {
      const double* g = leaves[k].grad();
      analytic[k].assign(g, g + inputs[k].shape.numel());
    }
  const double l0 = weighted(y, w);

  std::vector<GradInput> probe = inputs;
  std::ostringstream worst;
  for (size_t k = 0; k < inputs.size(); ++k) {
    if (!inputs[k].needs_grad) continue;
    const int64_t n = inputs[k].shape.numel();
    std::vector<int64_t> coords(n);
    std::iota(coords.begin(), coords.end(), 0);
    if (n > opt.max_checked) {  // seeded partial Fisher-Yates
      for (int i = 0; i < opt.max_checked; ++i) std::swap(coords[i], coords[i + rng.below(n - i)]);
      coords.resize(opt.max_checked);
    }
    for (int64_t j : coords) {
      const double x0 = inputs[k].value[j];
      probe[k].value[j] = x0 + opt.eps;
      const double lp = weighted(build(t, f, probe, leaves), w);
      probe[k].value[j] = x0 - opt.eps;
      const double lm = weighted(build(t, f, probe, leaves), w);
      probe[k].value[j] = x0;
      const double numeric = (lp - lm) / (2 * opt.eps);
      const double fwd = (lp - l0) / opt.eps, bwd = (l0 - lm) / opt.eps;
      if (std::abs(fwd - bwd) > opt.kink_tol * std::max({1.0, std::abs(fwd), std::abs(bwd)})) {
        ++res.skipped;
        continue;
      }
      const double a = analytic[k][j];
      const double err = std::abs(a - numeric) / std::max({std::abs(a), std::abs(numeric), opt.floor});
      ++res.checked;
      if (!std::isfinite(a) || err > res.max_error || !std::isfinite(err)) {
        res.max_error = std::isfinite(err) && std::isfinite(a) ? err : INFINITY;
        worst.str("");
        worst << "input " << k << " " << inputs[k].shape.str() << " element " << j << ": analytic " << a << ", numeric "
              << numeric << ", error " << err;
      }
    }
  }
  res.ok = res.max_error <= opt.tol && res.checked > 0;
  res.message = res.checked == 0 ? "no coordinate could be checked (all on kinks)" : worst.str();
  return res;
}

}  // namespace ukmd::ad
