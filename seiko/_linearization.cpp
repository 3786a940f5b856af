// The model terms of one SEIKO step in one compiled call (seiko.linearization documents them).
//
// At a configuration q, with every enabled contact's state wrench λ and a known external base
// wrench w_ext:
//
//   - the frame placement and LOCAL_WORLD_ALIGNED Jacobian (rows [linear; angular]) of every
//     effector;
//   - the static residual r0 = G(q) − Σ_plane J^L_cᵀ λ_c − Σ_point J^W_c,linᵀ C_c λ_c − J^W_bᵀ w_ext
//     and its derivative D = ∂r/∂q (tangent space), where pinocchio's
//     computeStaticTorqueDerivatives holds every wrench fixed in its *local* frame: right for
//     planes; a point force f_W and the base wrench [f; τ] are fixed in the *world*, which
//     subtracts J_linᵀ [f]× J_ang (and J_angᵀ [τ]× J_ang) from it (seiko_algorithm.md §15);
//   - E = [ D | −J^L_c1ᵀ | … | −J^W_ck,linᵀ C_ck | … ], a plane's local Jacobian being
//     J^L = [Rᵀ J^W_lin; Rᵀ J^W_ang] (so −J^Lᵀ = [−J^W_linᵀ R | −J^W_angᵀ R]);
//   - the centroidal momentum map (rows [linear; angular]) and the centre of mass.
//
// Python composes the same from pinocchio's bindings in ~130 µs for Talos, most of it converting
// and copying small matrices; here it is ~25 µs. The outputs are numpy arrays the caller owns
// (C order), written in place.

#include "_kernel.hpp"

#include <pinocchio/algorithm/centroidal.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>

#include <eigenpy/eigenpy.hpp>

#include <boost/python.hpp>

#include <vector>

namespace bp = boost::python;
using namespace seiko;

namespace {

// One enabled contact: which effector, its kind, its first column in x and, for a point, the
// world-fixed contact frame C its force is expressed in.
struct Contact {
  int effector;
  bool plane;
  int column;
  Eigen::Matrix3d rotation;
};

class Kernel {
 public:
  // ``model`` is kept alive by holding its Python object.
  Kernel(bp::object model, bp::list frames)
      : model_object_(model), model_(bp::extract<const pin::Model&>(model)()) {
    for (bp::ssize_t i = 0; i < bp::len(frames); ++i) {
      const int frame = bp::extract<int>(frames[i]);
      require(frame >= 0 && frame < static_cast<int>(model_.nframes), "frame id out of range");
      frames_.push_back(frame);
    }
    fext_.assign(model_.njoints, pin::Force::Zero());
    jacobian_.setZero(6, model_.nv);
    derivative_.setZero(model_.nv, model_.nv);
  }

  void add_contact(int effector, bool plane, int column, const Eigen::Matrix3d& rotation) {
    require(effector >= 0 && effector < static_cast<int>(frames_.size()), "contact effector out of range");
    require(column >= model_.nv, "contact columns start after the nv velocity columns");
    contacts_.push_back({effector, plane, column, rotation});
    wrench_size_ += plane ? 6 : 3;
    columns_ = std::max(columns_, column + (plane ? 6 : 3));
  }

  void compute(pin::Data& data, const Vector& q, const Vector& wrenches, const Vector& base_wrench,
               bool momentum, Eigen::Ref<RowMatrix> jacobians, Eigen::Ref<RowMatrix> positions,
               Eigen::Ref<RowMatrix> rotations, Eigen::Ref<Vector> r0, Eigen::Ref<RowMatrix> E,
               Eigen::Ref<RowMatrix> momentum_map, Eigen::Ref<Vector> com) {
    const pin::Model& model = model_;
    const int nv = model.nv, k = static_cast<int>(frames_.size());
    require(q.size() == model.nq, "q has " + std::to_string(q.size()) + " entries, the model " +
                                      std::to_string(model.nq));
    require(wrenches.size() == wrench_size_, "the contact wrenches have the wrong size");
    require(base_wrench.size() == 0 || base_wrench.size() == 6, "the base wrench has 0 or 6 entries");
    require(jacobians.rows() == 6 * k && jacobians.cols() == nv, "jacobians must be (6 k, nv)");
    require(positions.rows() == k && positions.cols() == 3, "positions must be (k, 3)");
    require(rotations.rows() == 3 * k && rotations.cols() == 3, "rotations must be (3 k, 3)");
    require(r0.size() == nv && E.rows() == nv && E.cols() >= std::max(columns_, nv), "r0 or E too small");
    require(momentum_map.rows() == 6 && momentum_map.cols() == nv && com.size() == 3,
            "the momentum map must be (6, nv) and com (3)");

    pin::computeJointJacobians(model, data, q);
    pin::updateFramePlacements(model, data);
    for (int i = 0; i < k; ++i) {
      jacobian_.setZero();
      pin::getFrameJacobian(model, data, frames_[i], pin::LOCAL_WORLD_ALIGNED, jacobian_);
      jacobians.middleRows(6 * i, 6) = jacobian_;
      positions.row(i) = data.oMf[frames_[i]].translation().transpose();
      rotations.middleRows(3 * i, 3) = data.oMf[frames_[i]].rotation();
    }

    // fext: each wrench on its frame's parent joint, in that joint's frame.
    for (auto& force : fext_) force.setZero();
    std::vector<Eigen::Vector3d> point_forces;  // world forces of the point contacts, in order
    int offset = 0;
    for (const Contact& contact : contacts_) {
      const int frame_id = frames_[contact.effector];
      if (contact.plane) {
        add_frame_wrench(model, fext_, frame_id, pin::Force(wrenches.segment<6>(offset)));
        offset += 6;
      } else {
        point_forces.push_back(contact.rotation * wrenches.segment<3>(offset));
        add_frame_wrench(model, fext_, frame_id, world_force_in_frame(data.oMf[frame_id], point_forces.back()));
        offset += 3;
      }
    }
    const bool external = model.njoints > 1 && base_wrench.size() == 6 && (base_wrench.array() != 0.0).any();
    if (external) add_base_wrench(data, fext_, base_wrench);

    derivative_.setZero();
    pin::computeStaticTorqueDerivatives(model, data, q, fext_, derivative_);
    r0 = data.tau;  // the derivative pass leaves the residual itself in data.tau
    std::size_t point = 0;
    for (const Contact& contact : contacts_) {
      if (contact.plane) continue;
      const auto J = jacobians.middleRows(6 * contact.effector, 6);
      derivative_.noalias() -= J.topRows<3>().transpose() * (skew(point_forces[point++]) * J.bottomRows<3>());
    }
    if (external) {
      jacobian_.setZero();
      pin::getJointJacobian(model, data, 1, pin::LOCAL_WORLD_ALIGNED, jacobian_);
      const auto angular = jacobian_.bottomRows<3>();
      derivative_.noalias() -= (jacobian_.topRows<3>().transpose() * skew(base_wrench.head<3>()) +
                                angular.transpose() * skew(base_wrench.tail<3>())) * angular;
    }

    E.leftCols(nv) = derivative_;
    for (const Contact& contact : contacts_) {
      const auto J = jacobians.middleRows(6 * contact.effector, 6);
      if (contact.plane) {
        const Eigen::Matrix3d& R = data.oMf[frames_[contact.effector]].rotation();
        E.middleCols(contact.column, 3).noalias() = -J.topRows<3>().transpose() * R;
        E.middleCols(contact.column + 3, 3).noalias() = -J.bottomRows<3>().transpose() * R;
      } else {
        E.middleCols(contact.column, 3).noalias() = -J.topRows<3>().transpose() * contact.rotation;
      }
    }

    if (momentum) {
      pin::computeCentroidalMap(model, data, q);
      momentum_map = data.Ag;
      com = data.com[0];
    }
  }

 private:
  bp::object model_object_;
  const pin::Model& model_;
  std::vector<int> frames_;
  std::vector<Contact> contacts_;
  int wrench_size_ = 0;
  int columns_ = 0;
  ExternalForces fext_;
  pin::Data::Matrix6x jacobian_;
  Eigen::MatrixXd derivative_;
};

}  // namespace

BOOST_PYTHON_MODULE(_linearization) {
  eigenpy::enableEigenPy();
  bp::class_<Kernel, boost::noncopyable>(
      "Kernel",
      "The model terms of one contact set (seiko.linearization.Linearizer wraps it).",
      bp::init<bp::object, bp::list>(bp::args("self", "model", "frames")))
      .def("add_contact", &Kernel::add_contact, bp::args("self", "effector", "plane", "column", "rotation"))
      .def("compute", &Kernel::compute,
           bp::args("self", "data", "q", "wrenches", "base_wrench", "momentum", "jacobians", "positions",
                    "rotations", "r0", "E", "momentum_map", "com"));
}
