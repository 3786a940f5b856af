// One cycle of seiko.filters.FilterPoseCommand, compiled: clutch processing, sphere clamps,
// lowpass and bang-bang of a pose (seiko/filters/pose_command.py states the equations; its
// golden test holds this to the recorded outputs of the numpy/pinocchio implementation).
//
//   update(state, params, dt, clutch, raw_p, raw_R, v_lin, v_ang, center_p, center_R)
//       -> (position (3,), rotation (3, 3)), new arrays; ``state`` is updated in place.
//
// ``state`` is a float64 array of ``STATE_SIZE`` numbers whose slots ``STATE`` names (the
// Python class reads its properties from them), ``params`` the ``PARAMS`` numbers of a
// PoseFilterParams. Rotations inside are unit quaternions (x, y, z, w) and every operation is
// that of seiko.filters.quaternion, bang_bang, lowpass and clamp, in the same order: the same
// formulas, so that those modules document what this does.
// Conventions: ``offset(a, b) = log(a ⊗ b⁻¹)`` is the world rotation vector carrying b onto a,
// ``moved(q, δ) = exp(δ) ⊗ q``. Plain CPython and numpy C API: the whole cycle is one call, where
// the Python float version made some two hundred (12–18 µs a cycle; this is 2.9 µs with its
// argument conversions).

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include "_numpy_arguments.hpp"

#include <cmath>
#include <limits>

namespace {

struct Vec3 {
  double x, y, z;
};
struct Quat {
  double x, y, z, w;
};
using Mat3 = double[3][3];

constexpr Quat kIdentity{0.0, 0.0, 0.0, 1.0};
constexpr double kMinUpdateNorm = 1e-6;  // seiko.filters.clamp.MIN_UPDATE_NORM
constexpr double kSlerpLinear = 1.0 - std::numeric_limits<double>::epsilon();

// --- the state and the parameters --------------------------------------------------------------

enum Slot : int {
  kStarted = 0,      // 1: the tracker offset has been taken (relative mode)
  kIntegrating = 1,  // 1: the clutch is held
  kOffsetP = 2,      // 3: tracker offset position
  kOffsetR = 5,      // 9: tracker offset rotation, row-major
  kYawT = 14,        // 4: R_yawᵀ of the offset (at the press)
  kRpT = 18,         // 4: R_rpᵀ of the offset
  kYawCos = 22,      // 1
  kYawSin = 23,      // 1
  kAnchorP = 24,     // 3
  kAnchorQ = 27,     // 4
  kTargetP = 31,     // 3
  kTargetQ = 34,     // 4
  kLowpassP = 38,    // 3
  kLowpassQ = 41,    // 4
  kOutputP = 45,     // 3: bang-bang position
  kOutputV = 48,     // 3: its velocity
  kOutputQ = 51,     // 4: bang-bang rotation
  kOutputW = 55,     // 3: its world angular velocity
  kStateSize = 58,
};

enum Param : int {
  kRelative = 0, kLocalFrame, kScalingLin, kRadiusLin, kRadiusAng, kCutoff,
  kMaxVelLin, kMaxAccLin, kMaxVelAng, kMaxAccAng, kParamCount,
};

Vec3 vec(const double* s) { return {s[0], s[1], s[2]}; }
Quat quat(const double* s) { return {s[0], s[1], s[2], s[3]}; }
void put(double* s, const Vec3& v) { s[0] = v.x, s[1] = v.y, s[2] = v.z; }
void put(double* s, const Quat& q) { s[0] = q.x, s[1] = q.y, s[2] = q.z, s[3] = q.w; }

// --- quaternions (seiko.filters.quaternion) ----------------------------------------------------

Quat from_matrix(const Mat3& m) {
  const double trace = m[0][0] + (m[1][1] + m[2][2]);
  if (trace > 0.0) {
    double t = std::sqrt(trace + 1.0);
    const double w = 0.5 * t;
    t = 0.5 / t;
    return {(m[2][1] - m[1][2]) * t, (m[0][2] - m[2][0]) * t, (m[1][0] - m[0][1]) * t, w};
  }
  if (m[2][2] > (m[1][1] > m[0][0] ? m[1][1] : m[0][0])) {
    double t = std::sqrt(m[2][2] - m[0][0] - m[1][1] + 1.0);
    const double z = 0.5 * t;
    t = 0.5 / t;
    return {(m[0][2] + m[2][0]) * t, (m[1][2] + m[2][1]) * t, z, (m[1][0] - m[0][1]) * t};
  }
  if (m[1][1] > m[0][0]) {
    double t = std::sqrt(m[1][1] - m[2][2] - m[0][0] + 1.0);
    const double y = 0.5 * t;
    t = 0.5 / t;
    return {(m[0][1] + m[1][0]) * t, y, (m[2][1] + m[1][2]) * t, (m[0][2] - m[2][0]) * t};
  }
  double t = std::sqrt(m[0][0] - m[1][1] - m[2][2] + 1.0);
  const double x = 0.5 * t;
  t = 0.5 / t;
  return {x, (m[1][0] + m[0][1]) * t, (m[2][0] + m[0][2]) * t, (m[2][1] - m[1][2]) * t};
}

void to_matrix(const Quat& q, double* out) {
  const double tx = 2.0 * q.x, ty = 2.0 * q.y, tz = 2.0 * q.z;
  const double twx = tx * q.w, twy = ty * q.w, twz = tz * q.w;
  const double txx = tx * q.x, txy = ty * q.x, txz = tz * q.x;
  const double tyy = ty * q.y, tyz = tz * q.y, tzz = tz * q.z;
  const double m[9] = {1.0 - (tyy + tzz), txy - twz, txz + twy,
                       txy + twz, 1.0 - (txx + tzz), tyz - twx,
                       txz - twy, tyz + twx, 1.0 - (txx + tyy)};
  for (int i = 0; i < 9; ++i) out[i] = m[i];
}

Quat multiply(const Quat& a, const Quat& b) {
  return {a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y, a.w * b.y + a.y * b.w + a.z * b.x - a.x * b.z,
          a.w * b.z + a.z * b.w + a.x * b.y - a.y * b.x, a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z};
}

Vec3 offset(const Quat& a, const Quat& b) {
  const double x = a.x * b.w - a.w * b.x - a.y * b.z + a.z * b.y;
  const double y = a.y * b.w - a.w * b.y - a.z * b.x + a.x * b.z;
  const double z = a.z * b.w - a.w * b.z - a.x * b.y + a.y * b.x;
  const double w = a.w * b.w + a.x * b.x + a.y * b.y + a.z * b.z;
  const double n = std::sqrt(x * x + y * y + z * z);
  if (n == 0.0) return {0.0, 0.0, 0.0};
  double scale = 2.0 * std::atan2(n, w >= 0.0 ? w : -w) / n;
  if (w < 0.0) scale = -scale;
  return {scale * x, scale * y, scale * z};
}

Quat moved(const Quat& q, const Vec3& d) {
  const double theta = std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
  if (theta == 0.0) return q;
  const double half = 0.5 * theta;
  const double s = std::sin(half) / theta;
  const Quat e{s * d.x, s * d.y, s * d.z, std::cos(half)};
  const Quat r = multiply(e, q);
  const double n = std::sqrt(r.x * r.x + r.y * r.y + r.z * r.z + r.w * r.w);
  return {r.x / n, r.y / n, r.z / n, r.w / n};
}

Quat slerp(const Quat& a, const Quat& b, double t) {
  const double d = (a.x * b.x + a.z * b.z) + (a.y * b.y + a.w * b.w);
  const double abs_d = std::fabs(d);
  double scale_a, scale_b;
  if (abs_d >= kSlerpLinear) {
    scale_a = 1.0 - t;
    scale_b = t;
  } else {
    const double theta = std::acos(abs_d);
    const double sin_theta = std::sin(theta);
    scale_a = std::sin((1.0 - t) * theta) / sin_theta;
    scale_b = std::sin(t * theta) / sin_theta;
  }
  if (d < 0.0) scale_b = -scale_b;
  const Quat r{scale_a * a.x + scale_b * b.x, scale_a * a.y + scale_b * b.y, scale_a * a.z + scale_b * b.z,
               scale_a * a.w + scale_b * b.w};
  const double n = std::sqrt((r.x * r.x + r.z * r.z) + (r.y * r.y + r.w * r.w));
  return {r.x / n, r.y / n, r.z / n, r.w / n};
}

// --- sphere clamps (seiko.filters.clamp) --------------------------------------------------------

// The larger root ℓ of |o + ℓu| = radius, capped at ``length``; false when the line misses.
bool sphere_update_length(const Vec3& o, double radius, const Vec3& u, double length, double& out) {
  const double b = u.x * o.x + u.y * o.y + u.z * o.z;
  const double discriminant = b * b - ((o.x * o.x + o.y * o.y + o.z * o.z) - radius * radius);
  if (discriminant < 0.0) return false;
  const double root = -b + std::sqrt(discriminant);
  out = root < length ? root : length;
  return true;
}

Vec3 position_update_into_sphere(const Vec3& center, double radius, const Vec3& point, const Vec3& delta) {
  const double n = std::sqrt(delta.x * delta.x + delta.y * delta.y + delta.z * delta.z);
  if (n < kMinUpdateNorm) return point;
  const Vec3 u{delta.x / n, delta.y / n, delta.z / n};
  double length;
  if (!sphere_update_length({point.x - center.x, point.y - center.y, point.z - center.z}, radius, u, n, length)) return point;
  return {point.x + length * u.x, point.y + length * u.y, point.z + length * u.z};
}

Quat orientation_update_into_sphere(const Quat& center, double radius, const Quat& point, const Vec3& delta) {
  const double n = std::sqrt(delta.x * delta.x + delta.y * delta.y + delta.z * delta.z);
  if (n < kMinUpdateNorm) return point;
  const Vec3 u{delta.x / n, delta.y / n, delta.z / n};
  double length;
  if (!sphere_update_length(offset(point, center), radius, u, n, length)) return point;
  return moved(point, {length * u.x, length * u.y, length * u.z});
}

Vec3 position_into_sphere(const Vec3& center, double radius, const Vec3& point) {
  const Vec3 o{point.x - center.x, point.y - center.y, point.z - center.z};
  const double n = std::sqrt(o.x * o.x + o.y * o.y + o.z * o.z);
  if (n <= radius) return point;
  const double scale = radius / n;
  return {center.x + o.x * scale, center.y + o.y * scale, center.z + o.z * scale};
}

Quat orientation_into_sphere(const Quat& center, double radius, const Quat& point) {
  const Vec3 w = offset(point, center);
  const double n = std::sqrt(w.x * w.x + w.y * w.y + w.z * w.z);
  if (n <= radius) return point;
  const double scale = radius / n;
  return moved(center, {w.x * scale, w.y * scale, w.z * scale});
}

// --- lowpass and bang-bang (seiko.filters.lowpass, seiko.filters.bang_bang) ---------------------

// 1 − α of the Tustin lowpass, α = (1 − πf·dt)/(1 + πf·dt) clamped to [0, 1].
double lowpass_gain(double cutoff_hz, double dt) {
  const double half_omega_dt = M_PI * cutoff_hz * dt;
  double alpha = (1.0 - half_omega_dt) / (1.0 + half_omega_dt);
  // Python's min(max(α, 0), 1), which keeps a NaN (std::fmax would drop it).
  alpha = 0.0 > alpha ? 0.0 : alpha;
  alpha = 1.0 < alpha ? 1.0 : alpha;
  return 1.0 - alpha;
}

// One bang-bang step of one component towards (goal, 0): bang_bang._step, branch for branch.
void bang_bang_step(double& p, double& v, double goal, double max_vel, double max_acc, double dt) {
  if (v > max_vel) {
    v = max_vel;
  } else if (v < -max_vel) {
    v = -max_vel;
  }
  const double d = goal - p;
  const double s = d >= 0.5 * v * (v >= 0.0 ? v : -v) / max_acc ? 1.0 : -1.0;
  const double w0 = s * v;
  const double peak_sq = max_acc * s * d + 0.5 * w0 * w0;
  double w_peak = peak_sq > 0.0 ? std::sqrt(peak_sq) : 0.0;
  if (w0 > w_peak) w_peak = w0;
  double t_cruise = 0.0;
  if (w_peak > max_vel) {
    w_peak = max_vel;
    const double cruise = s * d - (max_vel * max_vel - 0.5 * w0 * w0) / max_acc;
    if (cruise > 0.0) t_cruise = cruise / max_vel;
  }
  const double a = s * max_acc;
  const double t1 = (w_peak - w0) / max_acc;
  if (dt < t1) {
    p = p + dt * (v + 0.5 * a * dt);
    v = v + a * dt;
    return;
  }
  const double vp = s * w_peak;
  p += 0.5 * (v + vp) * t1;
  dt -= t1;
  if (t_cruise > 0.0) {
    if (dt < t_cruise) {
      p = p + vp * dt;
      v = vp;
      return;
    }
    p += vp * t_cruise;
    dt -= t_cruise;
  }
  if (dt < w_peak / max_acc) {
    p = p + dt * (vp - 0.5 * a * dt);
    v = vp - a * dt;
    return;
  }
  p = goal;
  v = 0.0;
}

// --- clutch processing (seiko.filters.pose_command.PoseCommandProcessing) ----------------------

// The raw pose as the tracker offset, the clutch released.
void take_offset(double* s, const Vec3& raw_p, const Mat3& raw_R) {
  put(s + kOffsetP, raw_p);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) s[kOffsetR + 3 * i + j] = raw_R[i][j];
  s[kIntegrating] = 0.0;
}

// The tracker's displacement since the press, in the heading of the press; the offset follows
// the tracker while the clutch is released.
void clutch_displacement(double* s, const double* params, bool clutch, const Vec3& raw_p, const Mat3& raw_R,
                         Vec3& position, Quat& rotation) {
  if (!clutch) {
    take_offset(s, raw_p, raw_R);
    position = {0.0, 0.0, 0.0};
    rotation = kIdentity;
    return;
  }
  if (s[kIntegrating] == 0.0) {
    // yaw_split of the offset, frozen from the press on: R = R_yaw R_rp, R_yaw = Rz(atan2(R10, R00)).
    const double* R = s + kOffsetR;
    const double yaw = std::atan2(R[3], R[0]);
    const double c = std::cos(yaw), sn = std::sin(yaw);
    const Mat3 yaw_T = {{c, sn, 0.0}, {-sn, c, 0.0}, {0.0, 0.0, 1.0}};
    Mat3 rp_T;  // (R_yawᵀ R)ᵀ = Rᵀ R_yaw
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) rp_T[j][i] = yaw_T[i][0] * R[j] + yaw_T[i][1] * R[3 + j] + yaw_T[i][2] * R[6 + j];
    s[kYawCos] = c;
    s[kYawSin] = sn;
    put(s + kYawT, from_matrix(yaw_T));
    put(s + kRpT, from_matrix(rp_T));
  }
  const double scaling = params[kScalingLin], c = s[kYawCos], sn = s[kYawSin];
  const double dx = scaling * (raw_p.x - s[kOffsetP]), dy = scaling * (raw_p.y - s[kOffsetP + 1]),
               dz = scaling * (raw_p.z - s[kOffsetP + 2]);
  position = {c * dx + sn * dy, c * dy - sn * dx, dz};
  rotation = multiply(multiply(quat(s + kYawT), from_matrix(raw_R)), quat(s + kRpT));
  s[kIntegrating] = 1.0;
}

Vec3 rotate(const Mat3& R, const Vec3& v) {
  return {R[0][0] * v.x + R[0][1] * v.y + R[0][2] * v.z, R[1][0] * v.x + R[1][1] * v.y + R[1][2] * v.z,
          R[2][0] * v.x + R[2][1] * v.y + R[2][2] * v.z};
}

struct Inputs {
  double dt;
  bool clutch;
  Vec3 raw_p, v_lin, v_ang, center_p;
  Mat3 raw_R, center_R;
};

void relative_target(double* s, const double* params, const Inputs& in, const Quat& center_q) {
  if (s[kStarted] == 0.0) {  // the first raw pose is the offset
    take_offset(s, in.raw_p, in.raw_R);
    s[kStarted] = 1.0;
  }
  if (!in.clutch && s[kIntegrating] != 0.0) {  // released: the anchor drops what is unreachable
    put(s + kAnchorP, position_into_sphere(in.center_p, params[kRadiusLin], vec(s + kTargetP)));
    put(s + kAnchorQ, orientation_into_sphere(center_q, params[kRadiusAng], quat(s + kTargetQ)));
  }
  Vec3 pos_c;
  Quat rot_c;
  clutch_displacement(s, params, in.clutch, in.raw_p, in.raw_R, pos_c, rot_c);
  const double dt = in.dt;
  Vec3 delta_lin{dt * in.v_lin.x, dt * in.v_lin.y, dt * in.v_lin.z};
  Vec3 delta_ang{dt * in.v_ang.x, dt * in.v_ang.y, dt * in.v_ang.z};
  const bool local = params[kLocalFrame] != 0.0;
  if (local) {
    delta_lin = rotate(in.center_R, delta_lin);
    delta_ang = rotate(in.center_R, delta_ang);
  }
  const Vec3 anchor_p = position_update_into_sphere(in.center_p, params[kRadiusLin], vec(s + kAnchorP), delta_lin);
  const Quat anchor_q = orientation_update_into_sphere(center_q, params[kRadiusAng], quat(s + kAnchorQ), delta_ang);
  put(s + kAnchorP, anchor_p);
  put(s + kAnchorQ, anchor_q);
  if (local) {
    pos_c = rotate(in.center_R, pos_c);
    put(s + kTargetQ, multiply(anchor_q, rot_c));
  } else {
    put(s + kTargetQ, multiply(rot_c, anchor_q));
  }
  put(s + kTargetP, Vec3{anchor_p.x + pos_c.x, anchor_p.y + pos_c.y, anchor_p.z + pos_c.z});
}

void absolute_target(double* s, const double* params, const Inputs& in, const Quat& center_q) {
  put(s + kAnchorP, position_into_sphere(in.center_p, params[kRadiusLin], in.raw_p));
  put(s + kAnchorQ, orientation_into_sphere(center_q, params[kRadiusAng], from_matrix(in.raw_R)));
  for (int i = 0; i < 7; ++i) s[kTargetP + i] = s[kAnchorP + i];
  // A later switch to relative mode starts from this target, clutch released.
  s[kStarted] = 0.0;
  s[kIntegrating] = 0.0;
}

// lowpass then bang-bang, position and rotation.
void smooth(double* s, const double* params, double dt) {
  const double gain = lowpass_gain(params[kCutoff], dt);
  double* y = s + kLowpassP;
  const double* u = s + kTargetP;
  for (int i = 0; i < 3; ++i) y[i] = y[i] + gain * (u[i] - y[i]);
  put(s + kLowpassQ, slerp(quat(s + kLowpassQ), quat(s + kTargetQ), gain));
  const double step = dt < 0.0 ? 0.0 : dt;
  for (int i = 0; i < 3; ++i)
    bang_bang_step(s[kOutputP + i], s[kOutputV + i], y[i], params[kMaxVelLin], params[kMaxAccLin], step);
  const Vec3 u_ang = offset(quat(s + kLowpassQ), quat(s + kOutputQ));
  double d[3] = {0.0, 0.0, 0.0};
  const double goal[3] = {u_ang.x, u_ang.y, u_ang.z};
  for (int i = 0; i < 3; ++i)
    bang_bang_step(d[i], s[kOutputW + i], goal[i], params[kMaxVelAng], params[kMaxAccAng], step);
  put(s + kOutputQ, moved(quat(s + kOutputQ), {d[0], d[1], d[2]}));
}

// --- Python interface ---------------------------------------------------------------------------

// ``object`` as float64 numbers of the given shape (3 or 3×3; any array-like), copied to ``out``.
bool read(PyObject* object, int rows, double* out, const char* name) {
  PyArrayObject* array = reinterpret_cast<PyArrayObject*>(
      PyArray_FROMANY(object, NPY_DOUBLE, 0, 0, NPY_ARRAY_ALIGNED));
  if (!array) return false;
  const bool ok = rows == 0 ? PyArray_NDIM(array) == 1 && PyArray_DIM(array, 0) == 3
                            : PyArray_NDIM(array) == 2 && PyArray_DIM(array, 0) == 3 && PyArray_DIM(array, 1) == 3;
  if (!ok) {
    PyErr_Format(PyExc_ValueError, "%s must have shape %s", name, rows == 0 ? "(3,)" : "(3, 3)");
    Py_DECREF(array);
    return false;
  }
  const char* data = PyArray_BYTES(array);
  if (rows == 0) {
    const npy_intp stride = PyArray_STRIDE(array, 0);
    for (int i = 0; i < 3; ++i) out[i] = *reinterpret_cast<const double*>(data + i * stride);
  } else {
    const npy_intp row = PyArray_STRIDE(array, 0), column = PyArray_STRIDE(array, 1);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) out[3 * i + j] = *reinterpret_cast<const double*>(data + i * row + j * column);
  }
  Py_DECREF(array);
  return true;
}

PyObject* update(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  if (nargs != 10) {
    PyErr_SetString(PyExc_TypeError,
                    "update(state, params, dt, clutch, raw_p, raw_R, v_lin, v_ang, center_p, center_R)");
    return nullptr;
  }
  PyArrayObject* state_array = seiko::checked(args[0], NPY_DOUBLE, 1, kStateSize, -1, "state");
  PyArrayObject* params_array = state_array ? seiko::checked(args[1], NPY_DOUBLE, 1, kParamCount, -1, "params") : nullptr;
  if (!params_array) return nullptr;
  double* state = static_cast<double*>(PyArray_DATA(state_array));
  const double* params = static_cast<const double*>(PyArray_DATA(params_array));
  Inputs in;
  in.dt = PyFloat_AsDouble(args[2]);
  const int clutch = PyObject_IsTrue(args[3]);
  if (PyErr_Occurred() || clutch < 0) return nullptr;
  in.clutch = clutch != 0;
  if (!read(args[4], 0, &in.raw_p.x, "raw_p") || !read(args[5], 3, &in.raw_R[0][0], "raw_R") ||
      !read(args[6], 0, &in.v_lin.x, "v_lin") || !read(args[7], 0, &in.v_ang.x, "v_ang") ||
      !read(args[8], 0, &in.center_p.x, "center_p") || !read(args[9], 3, &in.center_R[0][0], "center_R"))
    return nullptr;
  // Every input is read before the state changes: a bad argument leaves the filter as it was.
  const Quat center_q = from_matrix(in.center_R);
  if (params[kRelative] != 0.0) {
    relative_target(state, params, in, center_q);
  } else {
    absolute_target(state, params, in, center_q);
  }
  smooth(state, params, in.dt);
  npy_intp vector_shape[1] = {3}, matrix_shape[2] = {3, 3};
  PyObject* position = PyArray_SimpleNew(1, vector_shape, NPY_DOUBLE);
  PyObject* rotation = position ? PyArray_SimpleNew(2, matrix_shape, NPY_DOUBLE) : nullptr;
  if (!rotation) {
    Py_XDECREF(position);
    return nullptr;
  }
  double* p = static_cast<double*>(PyArray_DATA(reinterpret_cast<PyArrayObject*>(position)));
  for (int i = 0; i < 3; ++i) p[i] = state[kOutputP + i];
  to_matrix(quat(state + kOutputQ), static_cast<double*>(PyArray_DATA(reinterpret_cast<PyArrayObject*>(rotation))));
  PyObject* pair = PyTuple_Pack(2, position, rotation);
  Py_DECREF(position);
  Py_DECREF(rotation);
  return pair;
}

PyMethodDef methods[] = {
    {"update", reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)()>(update)), METH_FASTCALL,
     "update(state, params, dt, clutch, raw_p, raw_R, v_lin, v_ang, center_p, center_R) -> (position, rotation)"},
    {nullptr, nullptr, 0, nullptr},
};

PyModuleDef module = {PyModuleDef_HEAD_INIT, "_pose_command", "One cycle of FilterPoseCommand.", -1, methods};

// The slots of ``state`` by name: (start, size).
bool add_layout(PyObject* m) {
  const struct {
    const char* name;
    int start, size;
  } slots[] = {
      {"started", kStarted, 1},    {"integrating", kIntegrating, 1}, {"offset_p", kOffsetP, 3},
      {"offset_R", kOffsetR, 9},   {"anchor_p", kAnchorP, 3},        {"anchor_q", kAnchorQ, 4},
      {"target_p", kTargetP, 3},   {"target_q", kTargetQ, 4},        {"lowpass_p", kLowpassP, 3},
      {"lowpass_q", kLowpassQ, 4}, {"output_p", kOutputP, 3},        {"output_v", kOutputV, 3},
      {"output_q", kOutputQ, 4},   {"output_w", kOutputW, 3},
  };
  PyObject* layout = PyDict_New();
  if (!layout) return false;
  for (const auto& slot : slots) {
    PyObject* entry = Py_BuildValue("(ii)", slot.start, slot.size);
    if (!entry || PyDict_SetItemString(layout, slot.name, entry) < 0) {
      Py_XDECREF(entry);
      Py_DECREF(layout);
      return false;
    }
    Py_DECREF(entry);
  }
  const char* params[] = {"use_raw_vr_pose", "is_local_frame", "scaling_lin", "clamp_radius_lin", "clamp_radius_ang",
                          "cutoff_freq", "max_vel_lin", "max_acc_lin", "max_vel_ang", "max_acc_ang"};
  PyObject* names = PyTuple_New(kParamCount);
  if (!names) {
    Py_DECREF(layout);
    return false;
  }
  for (int i = 0; i < kParamCount; ++i) PyTuple_SET_ITEM(names, i, PyUnicode_FromString(params[i]));
  return PyModule_AddObject(m, "STATE", layout) == 0 && PyModule_AddIntConstant(m, "STATE_SIZE", kStateSize) == 0 &&
         PyModule_AddObject(m, "PARAMS", names) == 0;
}

}  // namespace

PyMODINIT_FUNC PyInit__pose_command() {
  import_array();
  PyObject* m = PyModule_Create(&module);
  if (m && !add_layout(m)) {
    Py_DECREF(m);
    return nullptr;
  }
  return m;
}
