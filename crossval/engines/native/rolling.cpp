// The exact rolling reference's RKMK-DOP853 segments in C++ (crossval/engines/pinocchio_.py,
// class _Dop853Segments), called through ctypes by crossval/engines/native/__init__.py.
//
// It replicates, operation by operation, the Python code it replaces:
//   * the model: rebuilt from arrays extracted from the loaded pinocchio.Model (free-flyer root
//     and 1-dof revolute joints; placements, inertias, armature, gravity);
//   * the chart ODE right-hand side _Dop853Segments.rhs (pin::integrate, Jexp6 solved by LU
//     with partial pivoting, the rolling rows of PinocchioEngine._accelerations, 3 or 7 with
//     `locked`, the generalized torque of _generalized_torque for a constant motor torque);
//   * scipy 1.17's DOP853 (rk.py: RungeKutta._step_impl, rk_step, DOP853._estimate_error_norm,
//     common.select_initial_step; the tableau is passed in from scipy's own arrays);
//   * the chart splitting of _Dop853Segments.advance and the height reset and M-orthogonal
//     projection after each chart (PinocchioEngine._project, _project_locked).
// No Python objects cross the boundary: plain double/int arrays only.

#include <pinocchio/multibody.hpp>
#include <pinocchio/spatial.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/contact-dynamics.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/energy.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <string>
#include <vector>

namespace pin = pinocchio;
using Eigen::MatrixXd;
using Eigen::VectorXd;
// libpinocchio_default instantiates crba and nonLinearEffects for Eigen::Ref<const VectorXd>
// arguments: passing these (not VectorXd) keeps the compile short (no inline instantiation).
using CRef = Eigen::Ref<const VectorXd>;

namespace {

void put_error(char* err, int errlen, const std::string& msg) {
  if (err && errlen > 0) {
    std::strncpy(err, msg.c_str(), errlen - 1);
    err[errlen - 1] = '\0';
  }
}

struct Robot {
  pin::Model model;
  pin::Data* data = nullptr;
  ~Robot() { delete data; }
};

// Status codes of rs_advance (mirrored in __init__.py).
enum Status { OK = 0, DOP853_FAILED = 1, CHART_SINGULAR = 2, BAD_FIRST_STEP = 3,
              PROJECTION_SINGULAR = 4, CXX_ERROR = 5, Y0_NOT_FINITE = 6,
              GIMBAL_LOCK_MATRIX = 7, GIMBAL_LOCK_RATES = 8 };

// A(s, j) of the DOP853 tableau (12 x 12 used), B (12), C (12), E3, E5 (13).
struct Tableau {
  int n_stages = 12;
  std::vector<double> A, B, C, E3, E5;
};

struct Segments {
  Robot* robot;
  int nv, nq, n;           // n = 2 nv + 1
  double rtol, k, R, b_motor, b_roll, span_max, angle_max;
  double safety, min_factor, max_factor, error_exponent;
  int order;               // error estimator order (7)
  bool locked, project;
  int kkt_mode;            // 0: forwardDynamics(q, v, tau, J, gamma) (computeAllTerms); 1: crba + nle
  int pv[4];
  std::vector<int> keep;   // unlocked velocity indices
  Tableau tab;
  VectorXd atol;
  // work buffers
  VectorXd q0, qs, tg, uvec, vvec, a;
  MatrixXd Jc;
  VectorXd gamma;
  double tq[4];
  double gimbal_lock_sin = 1e-6;
  int pend_q[4];
  long long nfev = 0;
  double fail_t = 0.0;
  int status = OK;
};

// ---- the right-hand side (_Dop853Segments.rhs) --------------------------------------------
const VectorXd& accelerations(Segments& S, const VectorXd& q, const VectorXd& v,
                              const VectorXd& tau) {
  // PinocchioEngine._accelerations: rows J' = [I_3, k [z_B]x, 0] (+ S when locked), drift
  // B_omega x B_v.
  const double x = q[3], y = q[4], z = q[5], w = q[6];
  const double k = S.k;
  const double zx = k * 2.0 * (x * z - w * y), zy = k * 2.0 * (y * z + w * x),
               zz = k * (1.0 - 2.0 * (x * x + y * y));
  const double vx = v[0], vy = v[1], vz = v[2], wx = v[3], wy = v[4], wz = v[5];
  MatrixXd& Jc = S.Jc;
  Jc(0, 4) = -zz; Jc(0, 5) = zy;
  Jc(1, 3) = zz; Jc(1, 5) = -zx;
  Jc(2, 3) = -zy; Jc(2, 4) = zx;
  S.gamma[0] = wy * vz - wz * vy;
  S.gamma[1] = wz * vx - wx * vz;
  S.gamma[2] = wx * vy - wy * vx;
  pin::Model& model = S.robot->model;
  pin::Data& data = *S.robot->data;
  if (S.kkt_mode == 0)
    return pin::forwardDynamics(model, data, q, v, tau, Jc, S.gamma, 0.0);
  const CRef qr(q), vr(v);
  pin::crba(model, data, qr);
  pin::nonLinearEffects(model, data, qr, vr);
  return pin::forwardDynamics(model, data, tau, Jc, S.gamma, 0.0);
}

void base_rotation(const VectorXd& q, double R[3][3]) {
  // W_R_B = quat_wxyz_to_matrix(xyzw_to_wxyz(q[3:7])), the quaternion normalized first
  const double nrm = std::sqrt(q[6] * q[6] + q[3] * q[3] + q[4] * q[4] + q[5] * q[5]);
  const double w = q[6] / nrm, x = q[3] / nrm, y = q[4] / nrm, z = q[5] / nrm;
  R[0][0] = 1 - 2 * (y * y + z * z);
  R[0][1] = 2 * (x * y - w * z);
  R[0][2] = 2 * (x * z + w * y);
  R[1][0] = 2 * (x * y + w * z);
  R[1][1] = 1 - 2 * (x * x + z * z);
  R[1][2] = 2 * (y * z - w * x);
  R[2][0] = 2 * (x * z - w * y);
  R[2][1] = 2 * (y * z + w * x);
  R[2][2] = 1 - 2 * (x * x + y * y);
}

void generalized_torque(Segments& S, const VectorXd& q, const double* vv) {
  // PinocchioEngine._generalized_torque with a constant torque tq.
  S.tg.setZero();
  for (int i = 0; i < 4; ++i) S.tg[S.pv[i]] = S.tq[i] - S.b_motor * vv[S.pv[i]];
  if (S.b_roll != 0.0) {
    double Rm[3][3];
    base_rotation(q, Rm);
    double F[3];
    for (int i = 0; i < 3; ++i)
      F[i] = -S.b_roll * (Rm[i][0] * vv[0] + Rm[i][1] * vv[1] + Rm[i][2] * vv[2]);
    F[2] = 0.0;
    for (int i = 0; i < 3; ++i) S.tg[i] += Rm[0][i] * F[0] + Rm[1][i] * F[1] + Rm[2][i] * F[2];
  }
}

bool rhs(Segments& S, double t, const double* y, double* dy) {
  S.nfev += 1;
  const int nv = S.nv;
  pin::Model& model = S.robot->model;
  for (int i = 0; i < nv; ++i) { S.uvec[i] = y[i]; S.vvec[i] = y[nv + i]; }
  pin::integrate(model, S.q0, S.uvec, S.qs);
  generalized_torque(S, S.qs, y + nv);
  for (int i = 0; i < nv; ++i) dy[i] = y[nv + i];  // the pendulums' block: identity
  // chart_rate: u6' = Jexp6(u6)^-1 v6 (LU with partial pivoting, as LAPACK dgesv)
  Eigen::Matrix<double, 6, 6> Jx;
  pin::Jexp6(pin::Motion(S.uvec.head<6>()), Jx);
  Eigen::PartialPivLU<Eigen::Matrix<double, 6, 6>> lu(Jx);
  for (int i = 0; i < 6; ++i)
    if (lu.matrixLU()(i, i) == 0.0) {
      S.status = CHART_SINGULAR;
      S.fail_t = t;
      return false;
    }
  Eigen::Matrix<double, 6, 1> r = lu.solve(S.vvec.head<6>());
  for (int i = 0; i < 6; ++i) dy[i] = r[i];
  const VectorXd& a = accelerations(S, S.qs, S.vvec, S.tg);
  for (int i = 0; i < nv; ++i) dy[nv + i] = a[i];
  double p = 0.0;
  for (int i = 0; i < 4; ++i) p += S.tq[i] * y[nv + S.pv[i]];
  dy[2 * nv] = p;
  return true;
}

// ---- scipy's DOP853 ------------------------------------------------------------------------
double rms(const std::vector<double>& x) {  // common.norm: ||x|| / sqrt(n)
  double s = 0.0;
  for (double xi : x) s += xi * xi;
  return std::sqrt(s) / std::pow(static_cast<double>(x.size()), 0.5);
}

struct Dop853 {
  Segments& S;
  int n;
  double t, t_bound, direction, h_abs;
  std::vector<double> y, f, K, y_new, f_new, ytmp, scale, e5, e3;
  bool running = true, failed = false;

  Dop853(Segments& s, double t0, const std::vector<double>& y0, double tb)
      : S(s), n(s.n), t(t0), t_bound(tb), y(y0), f(s.n), K(13 * s.n), y_new(s.n), f_new(s.n),
        ytmp(s.n), scale(s.n), e5(s.n), e3(s.n) {
    direction = (tb != t0) ? ((tb - t0) > 0 ? 1.0 : -1.0) : 1.0;
  }

  bool init(double first_step, bool have_first) {  // RungeKutta.__init__
    if (!rhs(S, t, y.data(), f.data())) return false;
    if (!have_first) return select_initial_step();
    if (first_step <= 0 || first_step > std::abs(t_bound - t)) {
      S.status = BAD_FIRST_STEP;
      return false;
    }
    h_abs = first_step;
    return true;
  }

  bool select_initial_step() {  // common.select_initial_step (max_step = inf)
    const double interval_length = std::abs(t_bound - t);
    if (interval_length == 0.0) { h_abs = 0.0; return true; }
    std::vector<double> tmp(n);
    for (int i = 0; i < n; ++i) scale[i] = S.atol[i] + std::abs(y[i]) * S.rtol;
    for (int i = 0; i < n; ++i) tmp[i] = y[i] / scale[i];
    const double d0 = rms(tmp);
    for (int i = 0; i < n; ++i) tmp[i] = f[i] / scale[i];
    const double d1 = rms(tmp);
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    h0 = std::min(h0, interval_length);
    for (int i = 0; i < n; ++i) ytmp[i] = y[i] + h0 * direction * f[i];
    std::vector<double> f1(n);
    if (!rhs(S, t + h0 * direction, ytmp.data(), f1.data())) return false;
    for (int i = 0; i < n; ++i) tmp[i] = (f1[i] - f[i]) / scale[i];
    const double d2 = rms(tmp) / h0;
    double h1;
    if (d1 <= 1e-15 && d2 <= 1e-15)
      h1 = std::max(1e-6, h0 * 1e-3);
    else
      h1 = std::pow(0.01 / std::max(d1, d2), 1.0 / (S.order + 1));
    h_abs = std::min(std::min(100 * h0, h1), interval_length);
    return true;
  }

  bool rk_step(double h) {  // rk.rk_step; K rows 0..12
    const Tableau& T = S.tab;
    const int ns = T.n_stages;
    std::copy(f.begin(), f.end(), K.begin());
    for (int s = 1; s < ns; ++s) {
      for (int i = 0; i < n; ++i) {
        double acc = 0.0;
        for (int j = 0; j < s; ++j) acc += K[j * n + i] * T.A[s * ns + j];
        ytmp[i] = y[i] + acc * h;
      }
      if (!rhs(S, t + T.C[s] * h, ytmp.data(), &K[s * n])) return false;
    }
    for (int i = 0; i < n; ++i) {
      double acc = 0.0;
      for (int j = 0; j < ns; ++j) acc += K[j * n + i] * T.B[j];
      y_new[i] = y[i] + h * acc;
    }
    if (!rhs(S, t + h, y_new.data(), f_new.data())) return false;
    std::copy(f_new.begin(), f_new.end(), K.begin() + ns * n);
    return true;
  }

  double error_norm(double h) {  // DOP853._estimate_error_norm
    const Tableau& T = S.tab;
    double s5 = 0.0, s3 = 0.0;
    for (int i = 0; i < n; ++i) {
      double a5 = 0.0, a3 = 0.0;
      for (int j = 0; j <= T.n_stages; ++j) {
        a5 += K[j * n + i] * T.E5[j];
        a3 += K[j * n + i] * T.E3[j];
      }
      a5 /= scale[i];
      a3 /= scale[i];
      s5 += a5 * a5;
      s3 += a3 * a3;
    }
    double n5 = std::sqrt(s5), n3 = std::sqrt(s3);
    const double err5_norm_2 = n5 * n5, err3_norm_2 = n3 * n3;
    if (err5_norm_2 == 0 && err3_norm_2 == 0) return 0.0;
    const double denom = err5_norm_2 + 0.01 * err3_norm_2;
    return std::abs(h) * err5_norm_2 / std::sqrt(denom * n);
  }

  bool step_impl() {  // RungeKutta._step_impl (max_step = inf); false on failure
    const double min_step =
        10 * std::abs(std::nextafter(t, direction * std::numeric_limits<double>::infinity()) - t);
    double habs = h_abs < min_step ? min_step : h_abs;
    bool accepted = false, rejected = false;
    double t_new = t;
    while (!accepted) {
      if (habs < min_step) return false;
      double h = habs * direction;
      t_new = t + h;
      if (direction * (t_new - t_bound) > 0) t_new = t_bound;
      h = t_new - t;
      habs = std::abs(h);
      if (!rk_step(h)) return false;
      for (int i = 0; i < n; ++i)
        scale[i] = S.atol[i] + std::max(std::abs(y[i]), std::abs(y_new[i])) * S.rtol;
      const double en = error_norm(h);
      if (en < 1) {
        double factor = en == 0 ? S.max_factor
                                : std::min(S.max_factor, S.safety * std::pow(en, S.error_exponent));
        if (rejected) factor = std::min(1.0, factor);
        habs *= factor;
        accepted = true;
      } else {
        habs *= std::max(S.min_factor, S.safety * std::pow(en, S.error_exponent));
        rejected = true;
      }
    }
    t = t_new;
    y.swap(y_new);
    h_abs = habs;
    f.swap(f_new);
    return true;
  }

  bool step() {  // OdeSolver.step
    if (t == t_bound) {
      running = false;
      return true;
    }
    if (!step_impl()) {
      if (S.status == OK) {
        S.status = DOP853_FAILED;
        S.fail_t = t;
      }
      running = false;
      failed = true;
      return false;
    }
    if (direction * (t - t_bound) >= 0) running = false;
    return true;
  }
};

// ---- projection after each chart -----------------------------------------------------------
// out = v - M^-1 J^T (J M^-1 J^T)^-1 J v (the M-orthogonal projection onto J v = 0); false where
// the LU of M or of J M^-1 J^T has a zero pivot.
bool project_on(const MatrixXd& M, const MatrixXd& J, const VectorXd& v, VectorXd& out) {
  auto singular = [](const MatrixXd& lu) {
    for (Eigen::Index i = 0; i < lu.rows(); ++i)
      if (lu(i, i) == 0.0) return true;
    return false;
  };
  Eigen::PartialPivLU<MatrixXd> luM(M);
  if (singular(luM.matrixLU())) return false;
  MatrixXd MiJT = luM.solve(J.transpose());
  Eigen::PartialPivLU<MatrixXd> luS(J * MiJT);
  if (singular(luS.matrixLU())) return false;
  out = v - MiJT * luS.solve(J * v);
  return true;
}

bool project(Segments& S, const VectorXd& q, VectorXd& v) {
  pin::Model& model = S.robot->model;
  pin::Data& data = *S.robot->data;
  pin::crba(model, data, CRef(q));
  MatrixXd M = data.M;
  M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
  const Eigen::Matrix3d Rw = Eigen::Quaterniond(q[6], q[3], q[4], q[5]).toRotationMatrix();
  MatrixXd J = MatrixXd::Zero(3, S.nv);
  J.block<3, 3>(0, 0) = Rw;
  J.block<1, 3>(0, 3) = -S.k * Rw.row(1);
  J.block<1, 3>(1, 3) = S.k * Rw.row(0);
  if (!S.locked) {
    VectorXd out;
    if (!project_on(M, J, v, out)) return false;
    v = out;
    return true;
  }
  const int m = static_cast<int>(S.keep.size());
  MatrixXd Mr(m, m), Jr(3, m);
  VectorXd vr(m);
  for (int i = 0; i < m; ++i) {
    vr[i] = v[S.keep[i]];
    for (int j = 0; j < m; ++j) Mr(i, j) = M(S.keep[i], S.keep[j]);
    for (int r = 0; r < 3; ++r) Jr(r, i) = J(r, S.keep[i]);
  }
  VectorXd outr;
  if (!project_on(Mr, Jr, vr, outr)) return false;
  v.setZero();
  for (int i = 0; i < m; ++i) v[S.keep[i]] = outr[i];
  return true;
}

// One chart of _Dop853Segments.advance: y from 0 (chart u), v, W over [ta, tb].
bool chart(Segments& S, VectorXd& q, VectorXd& v, double& W, double ta, double tb,
           long long* counters, double* h_next) {
  const int nv = S.nv;
  S.q0 = q;
  std::vector<double> y0(S.n, 0.0);
  for (int i = 0; i < nv; ++i) y0[nv + i] = v[i];
  y0[2 * nv] = W;
  for (double yi : y0)
    if (!std::isfinite(yi)) {  // scipy's check_arguments
      S.status = Y0_NOT_FINITE;
      S.fail_t = ta;
      return false;
    }
  const bool have = !std::isnan(*h_next);
  double first = 0.0;
  if (have) first = (tb - ta < *h_next) ? tb - ta : *h_next;  // Python min(h_next, tb - ta)
  Dop853 solver(S, ta, y0, tb);
  if (!solver.init(first, have)) return false;
  while (solver.running) {
    solver.step();
    counters[1] += 1;
  }
  if (solver.failed) return false;
  *h_next = solver.h_abs;
  VectorXd u(nv);
  for (int i = 0; i < nv; ++i) u[i] = solver.y[i];
  VectorXd qn(S.nq);
  pin::integrate(S.robot->model, q, u, qn);
  q = qn;
  for (int i = 0; i < nv; ++i) v[i] = solver.y[nv + i];
  W = solver.y[2 * nv];
  counters[2] += 1;
  if (S.project) {
    q[2] = S.R;
    if (!project(S, q, v)) {
      S.status = PROJECTION_SINGULAR;
      S.fail_t = tb;
      return false;
    }
  }
  return true;
}


// ---- one output sample (PinocchioEngine._rates' f, then _record) ----------------------------
// rec (per sample): q paper (9), qd paper (9), energy, work, resid, normal, height,
// tangential (2): 25 doubles. prev: the previous sample's paper q (Euler angles unwrapped to it).
const int REC = 25;

bool record(Segments& S, double t, const VectorXd& q, const VectorXd& v, double W,
            const double* prev, double* rec) {
  S.nfev += 1;
  pin::Model& model = S.robot->model;
  pin::Data& data = *S.robot->data;
  // rolling_accelerations: forwardDynamics with the body-frame rows (as _accelerations, which
  // replicates pinocchio.forwardDynamics bit for bit), M's upper triangle mirrored
  generalized_torque(S, q, v.data());
  {
    const int saved = S.kkt_mode;
    S.kkt_mode = 0;
    accelerations(S, q, v, S.tg);
    S.kkt_mode = saved;
  }
  MatrixXd& M = data.M;
  M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
  const Eigen::Matrix3d Rq = Eigen::Quaterniond(q[6], q[3], q[4], q[5]).toRotationMatrix();
  const Eigen::Vector3d lam = Rq * data.lambda_c.head<3>();
  // _paper_of: W_R_B of the normalized quaternion, z-x-z Euler angles and rates
  double R[3][3];
  base_rotation(q, R);
  const double c_th = std::min(std::max(R[2][2], -1.0), 1.0);
  const double s_th = std::hypot(R[0][2], R[1][2]);
  if (s_th < S.gimbal_lock_sin) {
    S.status = GIMBAL_LOCK_MATRIX;
    S.fail_t = t;
    rec[0] = std::atan2(s_th, c_th);
    return false;
  }
  const double theta = std::atan2(s_th, c_th);
  const double phi = std::atan2(R[0][2], -R[1][2]);
  const double psi = std::atan2(R[2][0], R[2][1]);
  if (!std::isfinite(theta) || std::abs(std::sin(theta)) < S.gimbal_lock_sin) {
    S.status = GIMBAL_LOCK_RATES;
    S.fail_t = t;
    rec[0] = theta;
    return false;
  }
  const double cp = std::cos(psi), sp = std::sin(psi), ct = std::cos(theta),
               st = std::sin(theta);
  const double wx = v[3], wy = v[4], wz = v[5];
  const double phid = (sp * wx + cp * wy) / st;
  const double thd = cp * wx - sp * wy;
  const double psd = wz - ct * phid;
  double eul[3] = {phi, theta, psi};
  if (prev) {  // unwrap_to: angle + 2 pi round((ref - angle) / (2 pi)), round half to even
    const double two_pi = 2.0 * M_PI;
    for (int i = 0; i < 3; ++i)
      eul[i] = eul[i] + two_pi * std::nearbyint((prev[i] - eul[i]) / two_pi);
  }
  for (int i = 0; i < 3; ++i) rec[i] = eul[i];
  rec[3] = q[0];
  rec[4] = q[1];
  for (int i = 0; i < 4; ++i) rec[5 + i] = q[S.pend_q[i]];
  rec[9] = phid; rec[10] = thd; rec[11] = psd;
  for (int i = 0; i < 2; ++i) rec[12 + i] = R[i][0] * v[0] + R[i][1] * v[1] + R[i][2] * v[2];
  for (int i = 0; i < 4; ++i) rec[14 + i] = v[S.pv[i]];
  // energy: 0.5 v M v + U (U by computePotentialEnergy: forward kinematics at q)
  double K = 0.0;
  for (int j = 0; j < S.nv; ++j) {
    double row = 0.0;
    for (int i = 0; i < S.nv; ++i) row += (0.5 * v[i]) * M(i, j);
    K += row * v[j];
  }
  rec[18] = K + pin::computePotentialEnergy(model, data, CRef(q));
  rec[19] = W;
  // resid: |(J v)[:2]| with the world-frame contact Jacobian of _contact_jacobian
  double Jv[2];
  for (int r = 0; r < 2; ++r) {
    double acc = Rq(r, 0) * v[0] + Rq(r, 1) * v[1] + Rq(r, 2) * v[2];
    const int o = r == 0 ? 1 : 0;
    const double sgn = r == 0 ? -S.k : S.k;
    acc += sgn * Rq(o, 0) * v[3] + sgn * Rq(o, 1) * v[4] + sgn * Rq(o, 2) * v[5];
    Jv[r] = acc;
  }
  rec[20] = std::sqrt(Jv[0] * Jv[0] + Jv[1] * Jv[1]);
  rec[21] = lam[2];
  rec[22] = q[2];
  rec[23] = lam[0];
  rec[24] = lam[1];
  return true;
}
}  // namespace

// The two entry points' shared frame: the torque set, (q, v, W) copied in, ``body`` run on the
// copies, the copies written back (on a failure too, with ``write_on_failure``), the
// evaluations counted and a C++ exception turned into CXX_ERROR with its message.
template <class Body>
static int guarded(Segments& S, double* q, double* v, double* W, const double* tau_const,
                   long long* counters, double* fail_t, char* err, int errlen,
                   bool write_on_failure, Body body) {
  try {
    S.status = OK;
    S.nfev = 0;
    for (int i = 0; i < 4; ++i) S.tq[i] = tau_const[i];
    VectorXd qq = Eigen::Map<VectorXd>(q, S.nq), vv = Eigen::Map<VectorXd>(v, S.nv);
    double WW = *W;
    const bool ok = body(qq, vv, WW);
    counters[0] += S.nfev;
    *fail_t = S.fail_t;
    if (ok || write_on_failure) {
      for (int i = 0; i < S.nq; ++i) q[i] = qq[i];
      for (int i = 0; i < S.nv; ++i) v[i] = vv[i];
      *W = WW;
    }
    return ok ? OK : S.status;
  } catch (const std::exception& e) {
    counters[0] += S.nfev;
    put_error(err, errlen, e.what());
    return CXX_ERROR;
  }
}

extern "C" {

// The model: for joints j = 1..njoints-1: parent, type (0 free flyer, 1..3 revolute x/y/z,
// 4 revolute about axes[3j..3j+2]), placement (row-major R then p: 12 per joint),
// inertia (mass, lever (3), I (3x3 row-major): 13 per joint); gravity (6: linear, angular);
// armature (nv).
void* rs_model_new(int njoints, const int* parents, const int* types, const double* axes,
                   const double* placements, const double* inertias, const double* gravity,
                   const double* armature, int nv_expected, char* err, int errlen) {
  try {
    Robot* r = new Robot();
    for (int j = 1; j < njoints; ++j) {
      const double* P = placements + 12 * j;
      Eigen::Matrix3d Rm;
      Rm << P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8];
      const pin::SE3 placement(Rm, Eigen::Vector3d(P[9], P[10], P[11]));
      const std::string name = "j" + std::to_string(j);
      pin::JointIndex id;
      switch (types[j]) {
        case 0: id = r->model.addJoint(parents[j], pin::JointModelFreeFlyer(), placement, name); break;
        case 1: id = r->model.addJoint(parents[j], pin::JointModelRX(), placement, name); break;
        case 2: id = r->model.addJoint(parents[j], pin::JointModelRY(), placement, name); break;
        case 3: id = r->model.addJoint(parents[j], pin::JointModelRZ(), placement, name); break;
        case 4: {
          const Eigen::Vector3d ax(axes[3 * j], axes[3 * j + 1], axes[3 * j + 2]);
          id = r->model.addJoint(parents[j], pin::JointModelRevoluteUnaligned(ax), placement, name);
          break;
        }
        default:
          delete r;
          put_error(err, errlen, "joint " + std::to_string(j) + ": unsupported joint type");
          return nullptr;
      }
      const double* I = inertias + 13 * j;
      Eigen::Matrix3d In;
      In << I[4], I[5], I[6], I[7], I[8], I[9], I[10], I[11], I[12];
      r->model.inertias[id] = pin::Inertia(I[0], Eigen::Vector3d(I[1], I[2], I[3]), In);
    }
    if (r->model.nv != nv_expected) {
      put_error(err, errlen, "nv " + std::to_string(r->model.nv) + " != " +
                                 std::to_string(nv_expected));
      delete r;
      return nullptr;
    }
    r->model.gravity = pin::Motion(Eigen::Vector3d(gravity[0], gravity[1], gravity[2]),
                                   Eigen::Vector3d(gravity[3], gravity[4], gravity[5]));
    for (int i = 0; i < r->model.nv; ++i) r->model.armature[i] = armature[i];
    r->data = new pin::Data(r->model);
    return r;
  } catch (const std::exception& e) {
    put_error(err, errlen, e.what());
    return nullptr;
  }
}

void rs_model_free(void* h) { delete static_cast<Robot*>(h); }

int rs_model_dims(void* h, int* nq, int* nv) {
  Robot* r = static_cast<Robot*>(h);
  *nq = r->model.nq;
  *nv = r->model.nv;
  return 0;
}

// M (nv x nv, full symmetric) by pin::crba at q.
int rs_crba(void* h, const double* q, double* M, char* err, int errlen) {
  try {
    Robot* r = static_cast<Robot*>(h);
    const int nv = r->model.nv;
    VectorXd qq = Eigen::Map<const VectorXd>(q, r->model.nq);
    pin::crba(r->model, *r->data, CRef(qq));
    MatrixXd& Md = r->data->M;
    Md.triangularView<Eigen::StrictlyLower>() =
        Md.transpose().triangularView<Eigen::StrictlyLower>();
    for (int i = 0; i < nv; ++i)
      for (int j = 0; j < nv; ++j) M[i * nv + j] = Md(i, j);
    return 0;
  } catch (const std::exception& e) {
    put_error(err, errlen, e.what());
    return CXX_ERROR;
  }
}

// a (nv), lambda (rows) of the KKT solve; J row-major (rows x nv). mode 0: forwardDynamics
// with q, v (computeAllTerms); mode 1: crba + nonLinearEffects, then the KKT solve.
int rs_forward_dynamics(void* h, const double* q, const double* v, const double* tau,
                        const double* J, int rows, const double* gamma, int mode, double* a,
                        double* lam, char* err, int errlen) {
  try {
    Robot* r = static_cast<Robot*>(h);
    pin::Model& m = r->model;
    pin::Data& d = *r->data;
    const int nv = m.nv;
    VectorXd qq = Eigen::Map<const VectorXd>(q, m.nq), vv = Eigen::Map<const VectorXd>(v, nv),
             tt = Eigen::Map<const VectorXd>(tau, nv), gg = Eigen::Map<const VectorXd>(gamma, rows);
    MatrixXd JJ(rows, nv);
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < nv; ++j) JJ(i, j) = J[i * nv + j];
    if (mode == 0) {
      pin::forwardDynamics(m, d, qq, vv, tt, JJ, gg, 0.0);
    } else {
      const CRef qr(qq), vr(vv);
      pin::crba(m, d, qr);
      pin::nonLinearEffects(m, d, qr, vr);
      pin::forwardDynamics(m, d, tt, JJ, gg, 0.0);
    }
    for (int i = 0; i < nv; ++i) a[i] = d.ddq[i];
    for (int i = 0; i < rows; ++i) lam[i] = d.lambda_c[i];
    return 0;
  } catch (const std::exception& e) {
    put_error(err, errlen, e.what());
    return CXX_ERROR;
  }
}

// cfg: rtol, k (= -CONTACT_OFFSET R), R, b_motor, b_roll, chart_max_span, chart_max_angle,
//      SAFETY, MIN_FACTOR, MAX_FACTOR, GIMBAL_LOCK_SIN
// icfg: locked, project, kkt_mode, error_estimator_order, n_stages, pend_idx_v[4],
//       pend_idx_q[4]
// tableau: A (n_stages^2, row-major), B (n_stages), C (n_stages), E3, E5 (n_stages + 1)
// atol: (2 nv + 1)
void* rs_seg_new(void* robot, const double* cfg, const int* icfg, const double* tableau,
                 const double* atol) {
  Robot* r = static_cast<Robot*>(robot);
  Segments* S = new Segments();
  S->robot = r;
  S->nv = r->model.nv;
  S->nq = r->model.nq;
  S->n = 2 * S->nv + 1;
  S->rtol = cfg[0]; S->k = cfg[1]; S->R = cfg[2]; S->b_motor = cfg[3]; S->b_roll = cfg[4];
  S->span_max = cfg[5]; S->angle_max = cfg[6];
  S->safety = cfg[7]; S->min_factor = cfg[8]; S->max_factor = cfg[9];
  S->gimbal_lock_sin = cfg[10];
  S->locked = icfg[0] != 0;
  S->project = icfg[1] != 0;
  S->kkt_mode = icfg[2];
  S->order = icfg[3];
  S->error_exponent = -1.0 / (S->order + 1);
  const int ns = icfg[4];
  for (int i = 0; i < 4; ++i) S->pv[i] = icfg[5 + i];
  for (int i = 0; i < 4; ++i) S->pend_q[i] = icfg[9 + i];
  for (int i = 0; i < S->nv; ++i)
    if (std::find(S->pv, S->pv + 4, i) == S->pv + 4) S->keep.push_back(i);
  S->tab.n_stages = ns;
  const double* p = tableau;
  S->tab.A.assign(p, p + ns * ns); p += ns * ns;
  S->tab.B.assign(p, p + ns); p += ns;
  S->tab.C.assign(p, p + ns); p += ns;
  S->tab.E3.assign(p, p + ns + 1); p += ns + 1;
  S->tab.E5.assign(p, p + ns + 1);
  S->atol = Eigen::Map<const VectorXd>(atol, S->n);
  S->q0 = VectorXd::Zero(S->nq);
  S->qs = VectorXd::Zero(S->nq);
  S->tg = VectorXd::Zero(S->nv);
  S->uvec = VectorXd::Zero(S->nv);
  S->vvec = VectorXd::Zero(S->nv);
  const int rows = S->locked ? 7 : 3;
  S->Jc = MatrixXd::Zero(rows, S->nv);
  S->Jc.block<3, 3>(0, 0).setIdentity();
  if (S->locked)
    for (int i = 0; i < 4; ++i) S->Jc(3 + i, S->pv[i]) = 1.0;
  S->gamma = VectorXd::Zero(rows);
  return S;
}

void rs_seg_free(void* h) { delete static_cast<Segments*>(h); }

// _Dop853Segments.advance's loop: t to t_next in charts of at most span_max s and about
// angle_max rad (from |omega| at t), each by chart(). False on a failure (S.status says which).
static bool charts(Segments& S, VectorXd& qq, VectorXd& vv, double& WW, double t,
                   double t_next, long long* counters, double* h_next) {
  const double span = t_next - t;
  const double omega = std::sqrt(vv[3] * vv[3] + vv[4] * vv[4] + vv[5] * vv[5]);
  const double lim_angle = omega > 0 ? S.angle_max / omega : S.span_max;
  const double limit = lim_angle < S.span_max ? lim_angle : S.span_max;
  const int n_charts = std::max(1, static_cast<int>(std::ceil(span / limit - 1e-9)));
  for (int j = 0; j < n_charts; ++j) {
    const double ta = t + span * j / n_charts;
    const double tb = j == n_charts - 1 ? t_next : t + span * (j + 1) / n_charts;
    if (!chart(S, qq, vv, WW, ta, tb, counters, h_next)) return false;
  }
  return true;
}

// _Dop853Segments.advance: (q, v, W) at t -> at t_next, in place (unchanged on a failure).
// counters: nfev, steps, charts (added to); h_next: in/out (NaN: None). Returns a Status;
// fail_t the time it names.
int rs_seg_advance(void* h, double* q, double* v, double* W, double t, double t_next,
                   const double* tau_const, long long* counters, double* h_next, double* fail_t,
                   char* err, int errlen) {
  Segments& S = *static_cast<Segments*>(h);
  return guarded(S, q, v, W, tau_const, counters, fail_t, err, errlen, false,
                 [&](VectorXd& qq, VectorXd& vv, double& WW) {
                   return charts(S, qq, vv, WW, t, t_next, counters, h_next);
                 });
}

// PinocchioEngine._simulate_dop853's loop: sample k recorded at ts[k] (rec, REC doubles each),
// then advanced to ts[k + 1]. *n_done: the samples recorded. Returns a Status (fail_t, and for
// gimbal lock the theta in the failed sample's rec[0]).
int rs_seg_run(void* h, double* q, double* v, double* W, const double* ts, int N,
               const double* tau_const, long long* counters, double* h_next, double* fail_t,
               double* rec, int* n_done, char* err, int errlen) {
  Segments& S = *static_cast<Segments*>(h);
  *n_done = 0;
  return guarded(S, q, v, W, tau_const, counters, fail_t, err, errlen, true,
                 [&](VectorXd& qq, VectorXd& vv, double& WW) {
                   for (int k = 0; k < N; ++k) {
                     if (!record(S, ts[k], qq, vv, WW, k ? rec + (k - 1) * REC : nullptr,
                                 rec + k * REC))
                       return false;
                     *n_done = k + 1;
                     if (k == N - 1) break;
                     if (!charts(S, qq, vv, WW, ts[k], ts[k + 1], counters, h_next)) return false;
                   }
                   return true;
                 });
}

}  // extern "C"
