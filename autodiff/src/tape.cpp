#include "ukmd/autodiff/tape.h"

#include <cmath>
#include <cstring>
#include <stdexcept>

namespace ukmd::ad {

template <class E>
E* Arena<E>::alloc(int64_t n) {
  constexpr int64_t align = 64 / static_cast<int64_t>(sizeof(E));
  n = std::max<int64_t>((n + align - 1) / align * align, align);
  while (cur_ < blocks_.size() && used_ + n > blocks_[cur_].size) {
    ++cur_;
    used_ = 0;
  }
  if (cur_ == blocks_.size()) {
    const int64_t size = std::max(block_elems_, n);
    void* p = std::aligned_alloc(64, static_cast<size_t>(size) * sizeof(E));
    if (!p) throw std::bad_alloc();
    blocks_.push_back(Block{std::unique_ptr<E[], Free>(static_cast<E*>(p)), size});
    used_ = 0;
  }
  E* out = blocks_[cur_].p.get() + used_;
  used_ += n;
  return out;
}

template <class E>
int64_t Arena<E>::capacity() const {
  int64_t c = 0;
  for (const Block& b : blocks_) c += b.size;
  return c;
}

template <class T>
Tape<T>::Tape() : values_(1 << 20), indices_(1 << 18) {
  nodes_.reserve(1024);
  edges_.reserve(2048);
}

template <class T>
uint32_t Tape<T>::new_node(const char* op, const Shape& s, bool needs_grad) {
  const uint32_t id = static_cast<uint32_t>(nodes_.size());
  Node<T>& n = nodes_.emplace_back();
  n.shape = s;
  n.op = op;
  n.born = generation_;
  const int64_t numel = s.numel();
  n.value = values_.alloc(numel);
  if (needs_grad && grad_enabled_) {
    n.grad = values_.alloc(numel);
    std::memset(n.grad, 0, sizeof(T) * static_cast<size_t>(numel));
  }
  n.in_begin = static_cast<uint32_t>(edges_.size());
  return id;
}

template <class T>
Var<T> Tape<T>::constant(const Shape& s, const T* data) {
  const uint32_t id = new_node("constant", s, false);
  std::memcpy(nodes_[id].value, data, sizeof(T) * static_cast<size_t>(s.numel()));
  return finish(id);
}

template <class T>
Var<T> Tape<T>::constant(const Shape& s, T fill) {
  const uint32_t id = new_node("constant", s, false);
  std::fill_n(nodes_[id].value, s.numel(), fill);
  return finish(id);
}

template <class T>
Var<T> Tape<T>::leaf(const Shape& s, const T* data) {
  const uint32_t id = new_node("leaf", s, true);
  std::memcpy(nodes_[id].value, data, sizeof(T) * static_cast<size_t>(s.numel()));
  return finish(id);
}

template <class T>
Var<T> Tape<T>::param(Parameter<T>& p) {
  if (static_cast<int64_t>(p.value.size()) != p.shape.numel() || p.grad.size() != p.value.size())
    throw std::invalid_argument("[autodiff] parameter '" + p.name + "' of shape " + p.shape.str() + " has " +
                                std::to_string(p.value.size()) + " values and " + std::to_string(p.grad.size()) +
                                " gradients");
  const uint32_t id = static_cast<uint32_t>(nodes_.size());
  Node<T>& n = nodes_.emplace_back();
  n.shape = p.shape;
  n.op = "param";
  n.born = generation_;
  n.value = p.value.data();
  n.grad = grad_enabled_ ? p.grad.data() : nullptr;
  n.in_begin = static_cast<uint32_t>(edges_.size());
  return finish(id);
}

template <class T>
uint32_t Tape<T>::add_node(const char* op, const Shape& shape, std::span<const Var<T>> inputs, BackwardFn bw) {
  bool needs = false;
  for (const Var<T>& v : inputs) {
    if (v.tape != this)
      throw std::invalid_argument(std::string("[autodiff] ") + op + ": an input belongs to another tape");
    check_live(v, op);
    needs = needs || nodes_[v.id].grad != nullptr;
  }
  needs = needs && grad_enabled_;
  const uint32_t id = new_node(op, shape, needs);
  for (const Var<T>& v : inputs) edges_.push_back(v.id);
  Node<T>& n = nodes_[id];
  n.in_count = static_cast<uint32_t>(inputs.size());
  n.backward = needs ? bw : nullptr;
  return id;
}

template <class T>
void Tape<T>::check_finite(const T* v, int64_t n, const char* op, const char* what) const {
  for (int64_t i = 0; i < n; ++i)
    if (!std::isfinite(v[i]))
      throw std::runtime_error(std::string("[autodiff] anomaly: op '") + op + "' produced " +
                               (std::isnan(v[i]) ? "NaN" : "Inf") + " in its " + what + " at element " +
                               std::to_string(i));
}

template <class T>
Var<T> Tape<T>::finish(uint32_t id) {
  if (anomaly_) {
    const Node<T>& n = nodes_[id];
    check_finite(n.value, n.numel(), n.op, "value");
  }
  return Var<T>{this, id, generation_};
}

template <class T>
void Tape<T>::check_live(const Var<T>& v, const char* what) const {
  if (v.id >= nodes_.size() || nodes_[v.id].born != v.generation)
    throw std::logic_error(std::string("[autodiff] ") + what +
                           ": a Var of a graph dropped by Tape::clear() (make it again after clear)");
}

template <class T>
void Tape<T>::backward(Var<T> out) {
  if (out.tape != this) throw std::invalid_argument("[autodiff] backward: foreign variable");
  if (nodes_[out.id].numel() != 1)
    throw std::invalid_argument("[autodiff] backward: output of shape " + nodes_[out.id].shape.str() +
                                " is not a single value; pass a seed");
  const T one = T(1);
  backward(out, &one);
}

template <class T>
void Tape<T>::backward(Var<T> out, const T* seed) {
  if (out.tape != this) throw std::invalid_argument("[autodiff] backward: foreign variable");
  check_live(out, "backward");
  if (backward_ran_)
    throw std::logic_error(
        "[autodiff] backward: this graph already ran backward (a second pass would add its "
        "gradients again); clear() the tape and build the graph again");
  backward_ran_ = true;
  Node<T>& root = nodes_[out.id];
  if (!root.grad) return;  // nothing upstream needs a gradient
  for (int64_t i = 0; i < root.numel(); ++i) root.grad[i] += seed[i];
  for (int64_t id = out.id; id >= 0; --id) {
    const Node<T>& n = nodes_[id];
    if (!n.backward) continue;
    n.backward(*this, n);
    if (anomaly_) {
      for (uint32_t k = 0; k < n.in_count; ++k) {
        const Node<T>& in = input(n, k);
        if (in.grad) check_finite(in.grad, in.numel(), n.op, "backward (input gradient)");
      }
    }
  }
}

template <class T>
void Tape<T>::clear() {
  ++generation_;
  backward_ran_ = false;
  nodes_.resize(kept_nodes_);
  edges_.resize(kept_edges_);
  values_.rewind(kept_values_);
  indices_.rewind(kept_indices_);
}

template <class T>
void Tape<T>::keep() {
  for (size_t id = kept_nodes_; id < nodes_.size(); ++id)
    if (nodes_[id].grad)
      throw std::logic_error(std::string("[autodiff] keep: node ") + std::to_string(id) + " ('" + nodes_[id].op +
                             "') carries a gradient; only constants and what is computed from them alone "
                             "can be kept");
  kept_nodes_ = nodes_.size(), kept_edges_ = edges_.size();
  kept_values_ = values_.mark(), kept_indices_ = indices_.mark();
}

template <class T>
void Tape<T>::reset() {
  kept_nodes_ = kept_edges_ = 0;
  kept_values_ = {}, kept_indices_ = {};
  clear();
}

template <class T>
std::vector<std::string> Tape<T>::op_names() const {
  std::vector<std::string> names;
  names.reserve(nodes_.size());
  for (const Node<T>& n : nodes_) names.emplace_back(n.op);
  return names;
}

template <class T>
T Var<T>::item() const {
  const Node<T>& n = node();
  if (n.numel() != 1)
    throw std::invalid_argument(std::string("[autodiff] item() on '") + n.op + "' of shape " + n.shape.str());
  return n.value[0];
}

template <class T>
Tape<T>& tape_of(const char* op, std::initializer_list<Var<T>> vars) {
  Tape<T>* t = nullptr;
  for (const Var<T>& v : vars) {
    if (!v.tape) throw std::invalid_argument(std::string("[autodiff] ") + op + ": empty variable");
    if (t && v.tape != t) throw std::invalid_argument(std::string("[autodiff] ") + op + ": inputs on different tapes");
    t = v.tape;
  }
  return *t;
}

template class Arena<float>;
template class Arena<double>;
template class Arena<int32_t>;
template class Tape<float>;
template class Tape<double>;
template struct Var<float>;
template struct Var<double>;
template Tape<float>& tape_of(const char*, std::initializer_list<Var<float>>);
template Tape<double>& tape_of(const char*, std::initializer_list<Var<double>>);

}  // namespace ukmd::ad
