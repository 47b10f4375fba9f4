// Core geometry types shared by the whole engine.
//   Points  #P x 3 float, row-major (x y z per row): the storage every kernel and index reads
//           in place (nanoflann adaptors and Embree queries never copy it).
//   Box     an oriented box (R, c, z): R's columns are the box axes (a proper rotation), c the
//           centre, z the half-extents; a world point x has local coordinates R^T (x - c).
//   MotionType  what a part does: nothing, turn about an axis (a hinge), or slide along it.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>

#include <Eigen/Core>

namespace ukmd {

using Vec3f = Eigen::Vector3f;
using Vec3d = Eigen::Vector3d;
using Mat3f = Eigen::Matrix3f;
using Mat3d = Eigen::Matrix3d;
using Points = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;
using PointsD = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

struct Box {
  Mat3f R = Mat3f::Identity();  // columns: box axes in world frame
  Vec3f c = Vec3f::Zero();      // centre, world frame
  Vec3f z = Vec3f::Zero();      // half-extents along R's columns
};

// The project's one motion type: the engine's kernels, the fits and the output all use it.
enum class MotionType : uint8_t { kStatic, kRotation, kTranslation };

// Its one name pair: "hinge", "slider", "static" (the output files' names); the reader also
// takes the loader's "rotation" and "translation". An unknown name throws
// std::invalid_argument naming it.
inline std::string_view motion_name(MotionType t) {
  return t == MotionType::kRotation ? "hinge" : t == MotionType::kTranslation ? "slider" : "static";
}
inline MotionType motion_from_name(std::string_view s) {
  if (s == "hinge" || s == "rotation") return MotionType::kRotation;
  if (s == "slider" || s == "translation") return MotionType::kTranslation;
  if (s == "static") return MotionType::kStatic;
  throw std::invalid_argument("unknown part type '" + std::string(s) + "'");
}

}  // namespace ukmd
