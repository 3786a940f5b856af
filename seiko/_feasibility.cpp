// The numbers of the independent feasibility check (seiko.feasibility documents what each means
// and turns them into its verdict and messages), from the model alone: its own Pinocchio data,
// none of the QP's terms.
//
// One check is three calls: ``begin(data, q)`` — frame placements at q; ``contact(...)`` once
// per enabled contact — its exact physics on the wrench and its drift; ``finish(...)`` — the
// static residual r = G(q) − Σ Jᵀλ − J_bᵀ w_ext of every wrench given, the torque and joint
// position margins, the centre of mass. Wrench conventions: planes [f; τ] in the contact frame,
// points the world force (their contact frame C: z the normal).
//
// The same in Python took ~130 µs for Talos on two feet, most of it converting small matrices
// between Pinocchio and numpy; the robot service runs it before every reference it publishes.

#include "_kernel.hpp"

#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <eigenpy/eigenpy.hpp>

#include <boost/python.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

namespace bp = boost::python;
using namespace seiko;

namespace {

// What a contact kind needs besides its wrench: its frame, friction and, for a plane, the rows
// of its stability matrix that bound the CoP and the yaw torque (each row · λ >= 0).
struct ContactKind {
  int frame;
  bool plane;
  double mu;  // Coulomb friction, with the preset's safety factor
  double half_x, half_y;
  RowMatrix cop_yaw_rows;
};

// The fields ``contact`` writes, in this order (seiko.feasibility.CONTACT_FIELDS names them).
constexpr int kContactFields = 18;
// The fields ``finish`` writes (seiko.feasibility.SUMMARY_FIELDS).
constexpr int kSummaryFields = 10;

class Checker {
 public:
  Checker(bp::object model, int nq_base, int nv_base, const Vector& torque_limit, const Vector& position_lower,
          const Vector& position_upper, double limit_slack)
      : model_object_(model),
        model_(bp::extract<const pin::Model&>(model)()),
        nq_base_(nq_base),
        nv_base_(nv_base),
        torque_limit_(torque_limit),
        position_lower_(position_lower),
        position_upper_(position_upper),
        limit_slack_(limit_slack) {
    const int nj = model_.nv - nv_base;
    require(nv_base >= 0 && nj >= 0 && model_.nq - nq_base == nj, "nq_base / nv_base do not fit the model");
    require(torque_limit.size() == nj && position_lower.size() == nj && position_upper.size() == nj,
            "the joint limits must have one entry per joint");
    fext_.assign(model_.njoints, pin::Force::Zero());
  }

  int add_kind(int frame, bool plane, double mu, double half_x, double half_y, const RowMatrix& cop_yaw_rows) {
    require(frame >= 0 && frame < static_cast<int>(model_.nframes), "frame id out of range");
    require(!plane || cop_yaw_rows.cols() == 6, "a plane's CoP and yaw rows act on [f; τ] (6 columns)");
    kinds_.push_back({frame, plane, mu, half_x, half_y, cop_yaw_rows});
    return static_cast<int>(kinds_.size()) - 1;
  }

  void begin(pin::Data& data, const Vector& q) {
    require(q.size() == model_.nq, "q has the wrong size");
    data_ = &data;
    pin::framesForwardKinematics(model_, data, q);
    for (auto& force : fext_) force.setZero();
  }

  // ``target_position`` (3) and ``target_rotation`` (3 x 3) may be empty: no drift check then.
  // ``out``: kContactFields numbers — normal force, tangential force, the largest cone excess
  // (<= 0 inside), the CoP ratio, the position and orientation drifts, the support position (3)
  // and rotation (3 x 3, row-major) where the contact holds the robot up.
  void contact(int kind_index, const Vector& wrench, const Eigen::Matrix3d& rotation, const Vector& target_position,
               const RowMatrix& target_rotation, Eigen::Ref<Vector> out) {
    require(data_ != nullptr, "begin() first");
    require(kind_index >= 0 && kind_index < static_cast<int>(kinds_.size()), "unknown contact kind");
    require(out.size() == kContactFields, "out has the wrong size");
    const ContactKind& kind = kinds_[kind_index];
    require(wrench.size() == (kind.plane ? 6 : 3), "a plane's wrench has 6 entries, a point's force 3");
    require(wrench.allFinite() && rotation.allFinite() && target_position.allFinite() && target_rotation.allFinite(),
            "non-finite wrench, frame or target");
    require(target_position.size() == 0 || target_position.size() == 3, "a target position has 3 entries");
    require(target_rotation.size() == 0 || (target_rotation.rows() == 3 && target_rotation.cols() == 3),
            "a target rotation is 3 x 3");
    const pin::SE3& placement = data_->oMf[kind.frame];

    Eigen::Matrix<double, 6, 1> local = Eigen::Matrix<double, 6, 1>::Zero();
    if (kind.plane) {
      local = wrench;
      add_frame_wrench(model_, fext_, kind.frame, pin::Force(local));
    } else {
      add_frame_wrench(model_, fext_, kind.frame, world_force_in_frame(placement, wrench));
      local.head<3>() = rotation.transpose() * wrench;
    }

    // No pulling, Coulomb's cone ‖f_t‖ <= μ f_n, and for a plane the CoP and yaw-torque rows.
    const double fn = local[2];
    const double tangential = std::hypot(local[0], local[1]);
    double excess = std::max(-fn, tangential - kind.mu * fn);
    double cop_ratio = 0.0;
    if (kind.plane) {
      excess = std::max(excess, -(kind.cop_yaw_rows * local).minCoeff());
      if (fn > 1e-9)
        cop_ratio = std::max(std::abs(local[4]) / (kind.half_x * fn), std::abs(local[3]) / (kind.half_y * fn));
    }
    double position_drift = 0.0, orientation_drift = 0.0;
    if (target_position.size() == 3) position_drift = (placement.translation() - target_position).norm();
    if (target_rotation.size() == 9 && kind.plane) {
      const Eigen::Matrix3d difference = target_rotation * placement.rotation().transpose();
      orientation_drift = pin::log3(difference).norm();
    }
    out[0] = fn;
    out[1] = tangential;
    out[2] = excess;
    out[3] = cop_ratio;
    out[4] = position_drift;
    out[5] = orientation_drift;
    out.segment<3>(6) = target_position.size() == 3 ? Eigen::Vector3d(target_position) : placement.translation();
    Eigen::Matrix3d support;
    if (!kind.plane)
      support = rotation;
    else if (target_rotation.size() == 9)
      support = target_rotation;
    else
      support = placement.rotation();
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(out.data() + 9) = support;
  }

  // ``base_wrench``: empty, or a world [f; τ] on the floating base (torque about its origin).
  // ``out``: kSummaryFields numbers — the largest base residual, the largest torque
  // inconsistency |r_j − τ|, the largest torque ratio |τ_i|/τ_max,i and its joint, the position
  // margin of the joint nearest its limits (slack included in the choice), that joint and its
  // margin with the slack (< 0: outside its limits), the CoM.
  void finish(const Vector& q, const Vector& tau, const Vector& base_wrench, Eigen::Ref<Vector> out) {
    require(data_ != nullptr, "begin() first");
    require(out.size() == kSummaryFields, "out has the wrong size");
    pin::Data& data = *data_;
    data_ = nullptr;
    const int nj = model_.nv - nv_base_;
    require(q.size() == model_.nq && tau.size() == nj, "q or tau has the wrong size");
    require(base_wrench.size() == 0 || base_wrench.size() == 6, "the base wrench has 0 or 6 entries");
    if (base_wrench.size() == 6 && nv_base_ > 0) add_base_wrench(data, fext_, base_wrench);
    // r = G(q) − Σ Jᵀλ over all nv rows, by one recursive pass (RNEA with v = a = 0).
    const Vector& residual = pin::computeStaticTorque(model_, data, q, fext_);
    out[0] = nv_base_ > 0 ? residual.head(nv_base_).cwiseAbs().maxCoeff() : 0.0;
    out[1] = nj > 0 ? (residual.tail(nj) - tau).cwiseAbs().maxCoeff() : 0.0;
    out[2] = out[3] = out[4] = out[5] = out[6] = 0.0;
    if (nj > 0) {
      Eigen::Index worst;
      out[2] = (tau.cwiseAbs().array() / torque_limit_.array()).maxCoeff(&worst);
      out[3] = static_cast<double>(worst);
      const Vector joints = q.tail(nj);
      const Vector margin = (joints - position_lower_).cwiseMin(position_upper_ - joints);
      const Vector slack = limit_slack_ * (position_upper_ - position_lower_);
      out[6] = (margin + slack).minCoeff(&worst);
      out[4] = margin[worst];
      out[5] = static_cast<double>(worst);
    }
    out.tail<3>() = nv_base_ > 0 ? pin::centerOfMass(model_, data, q, false) : Eigen::Vector3d::Zero();
  }

 private:
  bp::object model_object_;  // keeps the model alive
  const pin::Model& model_;
  int nq_base_, nv_base_;
  Vector torque_limit_, position_lower_, position_upper_;
  double limit_slack_;
  std::vector<ContactKind> kinds_;
  ExternalForces fext_;
  pin::Data* data_ = nullptr;
};

}  // namespace

BOOST_PYTHON_MODULE(_feasibility) {
  eigenpy::enableEigenPy();
  bp::scope().attr("CONTACT_FIELDS") = kContactFields;
  bp::scope().attr("SUMMARY_FIELDS") = kSummaryFields;
  bp::class_<Checker, boost::noncopyable>(
      "Checker", "The numbers of seiko.feasibility.FeasibilityChecker (which wraps it).",
      bp::init<bp::object, int, int, Vector, Vector, Vector, double>(bp::args(
          "self", "model", "nq_base", "nv_base", "torque_limit", "position_lower", "position_upper", "limit_slack")))
      .def("add_kind", &Checker::add_kind, bp::args("self", "frame", "plane", "mu", "half_x", "half_y", "cop_yaw_rows"))
      .def("begin", &Checker::begin, bp::args("self", "data", "q"))
      .def("contact", &Checker::contact,
           bp::args("self", "kind", "wrench", "rotation", "target_position", "target_rotation", "out"))
      .def("finish", &Checker::finish, bp::args("self", "q", "tau", "base_wrench", "out"));
}
