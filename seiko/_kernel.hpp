// What the compiled kernels of seiko (_linearization.cpp, _feasibility.cpp) share: argument
// checks that raise ValueError in Python, and how a wrench reaches Pinocchio's ``fext`` (one
// force per joint, in that joint's frame).
#pragma once

#include <pinocchio/multibody.hpp>
#include <pinocchio/spatial.hpp>

#include <stdexcept>
#include <string>

namespace seiko {

namespace pin = pinocchio;

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Vector = Eigen::VectorXd;
using ExternalForces = pin::container::aligned_vector<pin::Force>;

// Boost.Python turns std::invalid_argument into ValueError.
inline void require(bool condition, const std::string& message) {
  if (!condition) throw std::invalid_argument(message);
}

inline Eigen::Matrix3d skew(const Eigen::Vector3d& u) {
  Eigen::Matrix3d s;
  s << 0.0, -u[2], u[1], u[2], 0.0, -u[0], -u[1], u[0], 0.0;
  return s;
}

// A wrench [f; τ] expressed in frame ``frame_id`` at its origin, added on the frame's parent
// joint: the frame placement's dual action [R f; R τ + p × R f].
inline void add_frame_wrench(const pin::Model& model, ExternalForces& fext, int frame_id, const pin::Force& local) {
  const pin::Frame& frame = model.frames[frame_id];
  fext[frame.parentJoint] += frame.placement.act(local);
}

// A force in world axes at the origin of a frame whose world placement is ``placement``, as a
// wrench in that frame.
inline pin::Force world_force_in_frame(const pin::SE3& placement, const Eigen::Vector3d& world) {
  return pin::Force(placement.rotation().transpose() * world, Eigen::Vector3d::Zero());
}

// A world-axes wrench [f; τ] on the floating base (torque about the base origin), added on joint 1.
inline void add_base_wrench(const pin::Data& data, ExternalForces& fext, const Vector& world) {
  const Eigen::Matrix3d& R = data.oMi[1].rotation();
  fext[1] += pin::Force(R.transpose() * world.head<3>(), R.transpose() * world.tail<3>());
}

}  // namespace seiko
