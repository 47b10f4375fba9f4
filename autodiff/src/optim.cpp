#include "ukmd/autodiff/optim.h"

#include <stdexcept>

#include "ukmd/engine/adam_kernel.h"

namespace ukmd::ad {
namespace {

template <class T>
void check_groups(const std::vector<ParamGroup<T>>& groups, const char* who) {
  for (const ParamGroup<T>& g : groups)
    for (const Parameter<T>* p : g.params) {
      if (!p) throw std::invalid_argument(std::string("[autodiff] ") + who + ": null parameter");
      if (p->grad.size() != p->value.size())
        throw std::invalid_argument(std::string("[autodiff] ") + who + ": parameter '" + p->name +
                                    "' has mismatched value and gradient sizes");
    }
}

}  // namespace

template <class T>
Adam<T>::Adam(std::vector<ParamGroup<T>> groups, AdamOptions opt) : groups_(std::move(groups)), opt_(opt) {
  check_groups(groups_, "Adam");
  reset();
}

template <class T>
void Adam<T>::reset() {
  m_.clear();
  v_.clear();
  for (const ParamGroup<T>& g : groups_)
    for (const Parameter<T>* p : g.params) {
      m_.emplace_back(p->value.size(), T(0));
      v_.emplace_back(p->value.size(), T(0));
    }
  t_ = 0;
}

template <class T>
void Adam<T>::step() {
  ++t_;
  size_t k = 0;
  for (const ParamGroup<T>& g : groups_) {
    const AdamCoefficients c{g.lr, opt_.beta1, opt_.beta2, opt_.eps, t_};
    for (Parameter<T>* p : g.params) {
      adam_update(p->value.data(), m_[k].data(), v_[k].data(), p->grad.data(), static_cast<int64_t>(p->value.size()),
                  c);
      ++k;
    }
  }
}

template <class T>
void Adam<T>::zero_grad() {
  for (const ParamGroup<T>& g : groups_)
    for (Parameter<T>* p : g.params) p->zero_grad();
}

template <class T>
SGD<T>::SGD(std::vector<ParamGroup<T>> groups, double momentum) : groups_(std::move(groups)), momentum_(momentum) {
  check_groups(groups_, "SGD");
  for (const ParamGroup<T>& g : groups_)
    for (const Parameter<T>* p : g.params) buf_.emplace_back(momentum_ != 0 ? p->value.size() : 0, T(0));
}

template <class T>
void SGD<T>::step() {
  size_t k = 0;
  for (const ParamGroup<T>& g : groups_)
    for (Parameter<T>* p : g.params) {
      sgd_update(p->value.data(), buf_[k].empty() ? nullptr : buf_[k].data(), p->grad.data(),
                 static_cast<int64_t>(p->value.size()), g.lr, momentum_);
      ++k;
    }
}

template <class T>
void SGD<T>::zero_grad() {
  for (const ParamGroup<T>& g : groups_)
    for (Parameter<T>* p : g.params) p->zero_grad();
}

template class Adam<float>;
template class Adam<double>;
template class SGD<float>;
template class SGD<double>;

}  // namespace ukmd::ad
