#include "ukmd/nn/loss.h"

#include "ukmd/engine/check.h"

namespace ukmd::nn {
namespace {

template <class T>
void mse_backward(ad::Tape<T>& t, const ad::Node<T>& n) {
  const ad::Node<T>& np = t.input(n, 0);
  const ad::Node<T>& nt = t.input(n, 1);
  const int64_t count = np.numel();
  const T s = static_cast<T>(2.0 / double(count)) * n.grad[0];
  for (int64_t i = 0; i < count; ++i) {
    const T d = s * (np.value[i] - nt.value[i]);
    if (np.grad) np.grad[i] += d;
    if (nt.grad) nt.grad[i] -= d;
  }
}

}  // namespace

template <class T>
ad::Var<T> mse_loss(ad::Var<T> pred, ad::Var<T> target) {
  ad::Tape<T>& t = ad::tape_of<T>("mse_loss", {pred, target});
  UKMD_CHECK(pred.shape() == target.shape(), "[nn] mse_loss: pred " << pred.shape().str()
                                                 << " and target " << target.shape().str()
                                                 << " differ");
  UKMD_CHECK(pred.numel() > 0, "[nn] mse_loss: empty input");
  const uint32_t id = t.add_node("mse_loss", ad::Shape{}, {pred, target}, &mse_backward<T>);
  const ad::Node<T>& n = t.node(id);
  const T* p = t.input(n, 0).value;
  const T* q = t.input(n, 1).value;
  double acc = 0;  // in double: the loss is compared across steps
  for (int64_t i = 0; i < pred.numel(); ++i) acc += double(p[i] - q[i]) * double(p[i] - q[i]);
  n.value[0] = static_cast<T>(acc / double(pred.numel()));
  return t.finish(id);
}

template ad::Var<float> mse_loss(ad::Var<float>, ad::Var<float>);
template ad::Var<double> mse_loss(ad::Var<double>, ad::Var<double>);

}  // namespace ukmd::nn
