// The reverse-mode tape. A Tape<T> is a flat arena of nodes addressed by integer ids and
// filled in creation order, which is already a topological order: backward is one reverse
// loop, with no recursion and no reference counts. Values and gradients live in a chunked
// bump arena whose blocks are kept across clear(), so an optimisation loop that rebuilds
// the same graph every step allocates nothing after its first step, and pointers into the
// arena stay valid while the graph is built.
//
// Constants an optimisation loop needs at every step (the data, a target cloud) are recorded
// once and kept: keep() marks every node recorded so far, and clear() then drops only what
// came after, so the kept Vars stay live and their values are not copied again:
//   Var<float> Y = t.constant({n, 3}, y);  t.keep();
//   for (...) { t.clear(); Var<float> f = loss(t.param(p), Y); t.backward(f); opt.step(); }
//
// Gradients accumulate (+=), so an input used twice receives both contributions. A node
// carries a gradient buffer only when some input needs one: constants and everything
// computed only from constants are pruned from backward.
//
// Worked example, f = a*x^2 + b with x a parameter:
//   Tape<float> t;  Parameter<float> x("x", {3});
//   Var<float> X = t.param(x);
//   Var<float> f = sum(X * X * 2.0f + 1.0f);
//   t.backward(f);            // x.grad now holds 4 x
//
// T is float for real work and double for gradient checks; every op is instantiated for both.
// A tape is used by one thread at a time; heavy ops parallelise inside themselves.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <ostream>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "ukmd/autodiff/shape.h"

namespace ukmd::ad {

template <class T>
class Tape;

// A trainable tensor that lives outside any tape; its gradient accumulates across
// backward passes until zero_grad().
template <class T>
struct Parameter {
  std::string name;
  Shape shape;
  // 64-byte aligned like the tape's arena: Eigen's vectorised kernels over these buffers then
  // always start at an aligned element, so their summation order does not depend on where the
  // heap happened to place them (a resumed run trained its encoder to other last bits).
  std::vector<T, Eigen::aligned_allocator<T>> value;
  std::vector<T, Eigen::aligned_allocator<T>> grad;

  Parameter() = default;
  Parameter(std::string n, const Shape& s, T fill = T(0))
      : name(std::move(n)), shape(s), value(s.numel(), fill), grad(s.numel(), T(0)) {}
  int64_t numel() const { return shape.numel(); }
  void zero_grad() { std::fill(grad.begin(), grad.end(), T(0)); }
};

template <class T>
struct Node {
  using BackwardFn = void (*)(Tape<T>&, const Node<T>&);
  Shape shape;
  T* value = nullptr;
  T* grad = nullptr;  // null when no gradient flows here
  const char* op = "";
  BackwardFn backward = nullptr;
  uint32_t in_begin = 0, in_count = 0;  // slice of the tape's edge list
  // Saved data for backward: scalar parameters, integer parameters, and buffers on the arena.
  double p[4] = {0, 0, 0, 0};
  int64_t ip[4] = {0, 0, 0, 0};
  T* saved = nullptr;
  int32_t* idx = nullptr;
  uint32_t born = 0;  // the tape's clear() count when recorded (Var::generation must match)

  bool needs_grad() const { return grad != nullptr; }
  int64_t numel() const { return shape.numel(); }
};

// A light handle to a node on a tape.
template <class T>
struct Var {
  Tape<T>* tape = nullptr;
  uint32_t id = 0;
  uint32_t generation = 0;  // the tape's clear() count when made: a Var dies with its graph
                            // (unless the tape kept its node, Tape::keep)

  const Node<T>& node() const;
  const Shape& shape() const { return node().shape; }
  int64_t numel() const { return node().shape.numel(); }
  const T* data() const { return node().value; }
  const T* grad() const { return node().grad; }  // null when pruned
  T item() const;                                // the value of a one-element tensor
  bool needs_grad() const { return node().needs_grad(); }
};

// 64-byte aligned bump allocator over blocks kept across reset().
template <class E>
class Arena {
 public:
  explicit Arena(int64_t block_elems) : block_elems_(block_elems) {}
  E* alloc(int64_t n);
  void reset() { cur_ = 0, used_ = 0; }
  // Where the next allocation starts; rewind(m) frees everything allocated after m.
  struct Mark {
    size_t cur = 0;
    int64_t used = 0;
  };
  Mark mark() const { return {cur_, used_}; }
  void rewind(const Mark& m) { cur_ = m.cur, used_ = m.used; }
  int64_t capacity() const;  // elements reserved over all blocks
  size_t blocks() const { return blocks_.size(); }

 private:
  struct Free {
    void operator()(E* p) const { std::free(p); }
  };
  struct Block {
    std::unique_ptr<E[], Free> p;
    int64_t size;
  };
  int64_t block_elems_;
  std::vector<Block> blocks_;
  size_t cur_ = 0;
  int64_t used_ = 0;
};

template <class T>
class Tape {
 public:
  using BackwardFn = typename Node<T>::BackwardFn;

  Tape();

  // Leaves.
  Var<T> constant(const Shape& s, const T* data);  // copied; no gradient
  Var<T> constant(const Shape& s, T fill);
  Var<T> scalar(T v) { return constant(Shape{}, v); }
  Var<T> leaf(const Shape& s, const T* data);  // copied; gradient kept on the tape
  Var<T> param(Parameter<T>& p);               // in place; gradient accumulates in p.grad

  // Backward from a one-element tensor (seed 1), or from any tensor with an explicit
  // seed of out.numel() values. Once per graph: a second pass would run again over the
  // gradients the first left on the graph's nodes, so it throws. Parameter gradients add up
  // across graphs (clear(), build again, backward) until the optimiser's zero_grad().
  void backward(Var<T> out);
  void backward(Var<T> out, const T* seed);

  // Drops every node recorded since keep() (all of them when nothing is kept); keeps the
  // arena's blocks so the next graph reuses them. Every Var of a dropped node is dead: using
  // one throws std::logic_error.
  void clear();
  // Every node recorded so far survives clear(): constants and what is computed from them
  // alone (a node that carries a gradient throws std::logic_error, since its value would go
  // stale when a parameter moves). May be called again to keep more.
  void keep();
  // Drops every node, kept ones included.
  void reset();
  size_t kept() const { return kept_nodes_; }
  uint32_t generation() const { return generation_; }
  // Throws std::logic_error naming `what` when v is not a live Var of this tape's graph.
  void check_live(const Var<T>& v, const char* what) const;
  size_t size() const { return nodes_.size(); }
  int64_t arena_capacity() const { return values_.capacity(); }

  // Anomaly mode: after every forward op (and every backward step) values are checked for
  // NaN and Inf, and the first op that produced one is named in the exception.
  void set_anomaly_detection(bool on) { anomaly_ = on; }
  bool anomaly_detection() const { return anomaly_; }

  // Gradient recording (on by default). Off, every new node, leaves and parameters included,
  // carries no gradient and no backward: a forward-only evaluation (validation, a metric) that
  // allocates no gradient buffers and leaves parameters' gradients alone. NoGrad below turns it
  // off for a scope. Nodes made before keep theirs.
  void set_grad_enabled(bool on) { grad_enabled_ = on; }
  bool grad_enabled() const { return grad_enabled_; }

  // ---- for op writers ----
  // A new node whose value (shape.numel(), uninitialised) the op fills; its gradient buffer
  // is allocated and zeroed when any input needs a gradient.
  uint32_t add_node(const char* op, const Shape& shape, std::span<const Var<T>> inputs, BackwardFn bw);
  uint32_t add_node(const char* op, const Shape& shape, std::initializer_list<Var<T>> inputs, BackwardFn bw) {
    return add_node(op, shape, std::span<const Var<T>>(inputs.begin(), inputs.size()), bw);
  }
  // Called by an op once its value is written: runs the anomaly check and returns the handle.
  Var<T> finish(uint32_t id);

  Node<T>& node(uint32_t id) { return nodes_[id]; }
  const Node<T>& node(uint32_t id) const { return nodes_[id]; }
  const Node<T>& input(const Node<T>& n, uint32_t k) const { return nodes_[edges_[n.in_begin + k]]; }
  T* alloc(int64_t n) { return values_.alloc(n); }
  int32_t* alloc_index(int64_t n) { return indices_.alloc(n); }
  // Ops in the order they were recorded (for tests and coverage).
  std::vector<std::string> op_names() const;

 private:
  uint32_t new_node(const char* op, const Shape& s, bool needs_grad);
  void check_finite(const T* v, int64_t n, const char* op, const char* what) const;

  std::vector<Node<T>> nodes_;
  std::vector<uint32_t> edges_;
  Arena<T> values_;
  Arena<int32_t> indices_;
  bool anomaly_ = false;
  bool grad_enabled_ = true;
  bool backward_ran_ = false;  // since the last clear()
  uint32_t generation_ = 0;
  // the prefix keep() marked: node and edge counts, arena positions
  size_t kept_nodes_ = 0, kept_edges_ = 0;
  typename Arena<T>::Mark kept_values_;
  Arena<int32_t>::Mark kept_indices_;
};

// Every op validates its inputs with this: same tape, and (optionally) a required shape.
template <class T>
Tape<T>& tape_of(const char* op, std::initializer_list<Var<T>> vars);

template <class T>
inline const Node<T>& Var<T>::node() const {
  tape->check_live(*this, "a Var");
  return tape->node(id);
}

extern template class Tape<float>;
extern template class Tape<double>;
// Gradient recording off for a scope (as torch.no_grad), restored to what it was on exit:
//   { ad::NoGrad<float> off(tape); Var<float> val = loss(...); }
template <class T>
class NoGrad {
 public:
  explicit NoGrad(Tape<T>& t) : tape_(t), was_(t.grad_enabled()) { t.set_grad_enabled(false); }
  ~NoGrad() { tape_.set_grad_enabled(was_); }
  NoGrad(const NoGrad&) = delete;
  NoGrad& operator=(const NoGrad&) = delete;

 private:
  Tape<T>& tape_;
  bool was_;
};

// "Var[2,3] {1, 2, 3, 4, 5, 6}" (at most 8 values, then "..."); throws as any use of a dead Var.
template <class T>
std::ostream& operator<<(std::ostream& o, const Var<T>& v) {
  o << "Var" << v.shape() << " {";
  const int64_t n = v.numel(), shown = n < 8 ? n : 8;
  for (int64_t i = 0; i < shown; ++i) o << (i ? ", " : "") << v.data()[i];
  return o << (shown < n ? ", ...}" : "}");
}

extern template struct Var<float>;
extern template struct Var<double>;

}  // namespace ukmd::ad
