// The per-pair motion loss L_st of METHOD.md §4.3-4.7 (source joint s, target joint t):
//   transform   M4 = Bx_m(G(L(J(M_s)))),  B4 = Bx_b(G(B_s))   (§4.3, §4.4)
//   L_st = CD(M4, M_t)/|z^m_t|^2 + CD(B4, B_t)/|z^b_t|^2      reconstruction
//        + small-motion + local-alignment + collision (swept, relative to the rest pose)
//        + detachment (hinge: contacts; slider: base points to the moving box)
//        + centre detachment (hinge) + deformation,             weights of §11
// Every term but reconstruction can be switched off (MotionConfig::terms).
// Implementation: the whole chain is fused. The parameters map to one affine map per cloud
// (forward-mode partials carried through that small chain); the point loops (Chamfer nearest
// neighbours, penetration, detachment) produce dL/d(affine entries) by hand-written backward,
// so there is no per-point tape. T = float for work, double for gradient checks.
//
// Parameter layout (flat arrays): source block (kSourceParams) = axis a (3, unnormalised,
// world), pivot c (3, world; sliders ignore it and use the moving OBB centre); pair block
// (kPairParams) = value q (angle, rad / displacement along a/|a|), local translation l (3),
// global angle phi about +Y, global translation g (3), deformers p_m (6), p_b (6) ordered
// (x min, x max, y min, y max, z min, z max) in the respective box's axes.
#pragma once

#include <cstdint>

#include "ukmd/pipeline/motion/motion_config.h"
#include "ukmd/pipeline/motion/motion_joint.h"

namespace ukmd::pipeline {

inline constexpr int kSourceParams = 6;
inline constexpr int kPairParams = 20;
namespace pidx {                             // offsets inside the blocks
inline constexpr int kAxis = 0, kPivot = 3;  // source block
inline constexpr int kValue = 0, kLocal = 1, kPhi = 4, kGlobal = 5, kDeformM = 8, kDeformB = 14;  // pair
}  // namespace pidx

// The weighted terms of one L_st (each already multiplied by its weight).
struct LossTerms {
  double rec = 0, small = 0, local = 0, collision = 0, detach = 0, center_detach = 0, deform = 0;
  double total() const { return rec + small + local + collision + detach + center_detach + deform; }
};

// L_st for `source` -> `target` (target already pre-aligned, if at all) at the given
// parameters; gradients are accumulated (+=) into g_src (kSourceParams) and g_pair
// (kPairParams) when non-null. The rest-pose collision Col_0 is computed from the source.
// A convenience that rebuilds its data per call (tests, gradient checks); the optimiser keeps
// the data across epochs.
template <class T>
T motion_pair_loss(const MotionJoint& source, const MotionJoint& target, const MotionConfig& cfg, const T* src_params,
                   const T* pair_params, T* g_src, T* g_pair, LossTerms* terms = nullptr);

extern template float motion_pair_loss<float>(const MotionJoint&, const MotionJoint&, const MotionConfig&, const float*,
                                              const float*, float*, float*, LossTerms*);
extern template double motion_pair_loss<double>(const MotionJoint&, const MotionJoint&, const MotionConfig&,
                                                const double*, const double*, double*, double*, LossTerms*);

}  // namespace ukmd::pipeline
