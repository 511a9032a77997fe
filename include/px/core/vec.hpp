#pragma once
/// \file Small fixed-size vector type used for particle and geometry data (Eigen, no alignment
/// requirement: Vector3d is 24 bytes, so std::vector<Vec3> is a dense array of xyz triples).
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace px {
using Vec3 = Eigen::Vector3d;
using Vec3i = Eigen::Vector3i;
} // namespace px
