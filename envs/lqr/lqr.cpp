#include "envs/lqr/lqr.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <stdexcept>

namespace pgvar {
namespace {

std::string Shape(const Eigen::MatrixXd& m) {
  return std::to_string(m.rows()) + " x " + std::to_string(m.cols());
}

[[noreturn]] void Bad(const std::string& what) { throw std::invalid_argument("lqr: " + what); }

void CheckShape(const Eigen::MatrixXd& m, Eigen::Index rows, Eigen::Index cols, const char* name) {
  if (m.rows() != rows || m.cols() != cols)
    Bad(std::string(name) + " must be " + std::to_string(rows) + " x " + std::to_string(cols) +
        ", got " + Shape(m));
  if (!m.allFinite()) Bad(std::string(name) + " must be finite");
}

// Symmetric to rounding, and its smallest eigenvalue at least -tol (PSD) or above tol (PD),
// with tol relative to the largest: a matrix typed in a config is symmetric exactly or not at all.
void CheckSymmetric(const Eigen::MatrixXd& m, const char* name, bool definite) {
  const double scale = m.cwiseAbs().maxCoeff();
  if ((m - m.transpose()).cwiseAbs().maxCoeff() > 1e-12 * scale)
    Bad(std::string(name) + " must be symmetric");
  if (m.size() == 0) return;
  const Eigen::VectorXd eig =
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(m, Eigen::EigenvaluesOnly).eigenvalues();
  const double tol = 1e-12 * std::max(scale, 1e-300);
  if (definite ? !(eig.minCoeff() > tol) : eig.minCoeff() < -tol)
    Bad(std::string(name) +
        (definite ? " must be symmetric positive definite"
                  : " must be symmetric positive semi-definite") +
        " (smallest eigenvalue " + std::to_string(eig.minCoeff()) + ")");
}

}  // namespace

void ValidateLqrDef(const LqrDef& def) {
  const Eigen::Index n = def.A.rows(), m = def.B.cols();
  if (n < 1) Bad("A must be a non-empty square matrix");
  CheckShape(def.A, n, n, "A");
  if (m < 1) Bad("B must have at least one column");
  CheckShape(def.B, n, m, "B");
  CheckShape(def.Q, n, n, "Q");
  CheckShape(def.R, m, m, "R");
  CheckShape(def.Q_final, n, n, "Q_final");
  CheckShape(def.W, n, n, "W");
  CheckShape(def.x0_cov, n, n, "x0_cov");
  CheckShape(def.K, m, n, "K");
  if (def.x0_mean.size() != n)
    Bad("x0_mean must have " + std::to_string(n) + " entries, got " +
        std::to_string(def.x0_mean.size()));
  if (!def.x0_mean.allFinite()) Bad("x0_mean must be finite");
  CheckSymmetric(def.Q, "Q", false);
  CheckSymmetric(def.R, "R", true);
  CheckSymmetric(def.Q_final, "Q_final", false);
  CheckSymmetric(def.W, "W", false);
  CheckSymmetric(def.x0_cov, "x0_cov", false);
  if (def.horizon < 1) Bad("horizon must be >= 1, got " + std::to_string(def.horizon));
  if (!(def.discount > 0.0 && def.discount <= 1.0))
    Bad("discount must be in (0, 1], got " + std::to_string(def.discount));
  if (!std::isfinite(def.log_std)) Bad("log_std must be finite");
}

LqrDef WithLqrDefaults(LqrDef def) {
  const Eigen::Index n = def.A.rows(), m = def.B.cols();
  if (def.Q_final.size() == 0) def.Q_final = Eigen::MatrixXd::Zero(n, n);
  if (def.W.size() == 0) def.W = Eigen::MatrixXd::Zero(n, n);
  if (def.x0_mean.size() == 0) def.x0_mean = Eigen::VectorXd::Zero(n);
  if (def.x0_cov.size() == 0) def.x0_cov = Eigen::MatrixXd::Zero(n, n);
  if (def.K.size() == 0) def.K = Eigen::MatrixXd::Zero(m, n);
  return def;
}

LqrDef DoubleIntegratorDef() {
  LqrDef d;
  d.A = (Eigen::MatrixXd(2, 2) << 1, 0.1, 0, 1).finished();
  d.B = (Eigen::MatrixXd(2, 1) << 0, 0.1).finished();
  d.Q = (Eigen::MatrixXd(2, 2) << 1, 0, 0, 0.1).finished();
  d.R = (Eigen::MatrixXd(1, 1) << 0.01).finished();
  d.W = 1e-3 * Eigen::MatrixXd::Identity(2, 2);
  d.x0_mean = (Eigen::VectorXd(2) << 1, 0).finished();
  d.x0_cov = 0.1 * Eigen::MatrixXd::Identity(2, 2);
  d.K = (Eigen::MatrixXd(1, 2) << 0.8, 1.2).finished();
  d.log_std = -1;
  d.horizon = 20;
  return WithLqrDefaults(d);
}

LqrDef Symmetrized(LqrDef def) {
  for (Eigen::MatrixXd* s : {&def.Q, &def.R, &def.Q_final, &def.W, &def.x0_cov})
    *s = (0.5 * (*s + s->transpose())).eval();
  return def;
}

}  // namespace pgvar
