// Every autodiff op, and the list of their names. The gradient-check suite asserts that each
// name in kOpNames is recorded by at least one checked case: a new op is one header line
// here, its name below, and one registered case in tests/autodiff/ops/.
#pragma once

#include "ukmd/autodiff/ops/chamfer.h"
#include "ukmd/autodiff/ops/elementwise.h"
#include "ukmd/autodiff/ops/linalg.h"
#include "ukmd/autodiff/ops/penetration.h"
#include "ukmd/autodiff/ops/reduce.h"
#include "ukmd/autodiff/ops/rotation.h"
#include "ukmd/autodiff/ops/shape_ops.h"

namespace ukmd::ad {

inline constexpr const char* kOpNames[] = {
    // elementwise.h
    "neg",
    "exp",
    "log",
    "sqrt",
    "abs",
    "square",
    "reciprocal",
    "sin",
    "cos",
    "asin",
    "acos",
    "atan",
    "tanh",
    "sigmoid",
    "relu",
    "leaky_relu",
    "clamp",
    "add_scalar",
    "mul_scalar",
    "pow_scalar",
    "add",
    "sub",
    "mul",
    "div",
    "atan2",
    "minimum",
    "maximum",
    // reduce.h
    "sum",
    "mean",
    "sum_axis",
    "mean_axis",
    "max",
    "min",
    // linalg.h
    "matmul",
    "linear",
    "transpose",
    "dot",
    "cross",
    "norm",
    "normalize",
    // shape_ops.h
    "reshape",
    "slice",
    "concat",
    "index_select",
    "gather",
    "expand",
    // rotation.h
    "axis_angle_to_matrix",
    "rot_y",
    "quat_to_matrix",
    "matrix_to_quat",
    "rotate_points",
    "transform_points",
    // chamfer.h, penetration.h
    "chamfer",
    "swept_collision",
    "swept_box_detach",
    "swept_contact_detach",
};

}  // namespace ukmd::ad
