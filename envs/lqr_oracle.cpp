// The exact oracle of the LQR environment. The maths is in envs/LQR_NOTES.md.
//
// First moments. With F = A - B K, the closed loop x_{t+1} = F x_t + sigma B eps_t + w_t, and
// N_t the weight of the next state's cost seen from step t (N_{H-1} = Q_final, which the last
// reward pays undiscounted; N_t = discount P_{t+1} before that), the value matrices are
//   P_t = Q + K'RK + F' N_t F,   v_t(0) = -sigma^2 tr R - tr(N_t (sigma^2 BB' + W)) + n_t,
// with n_{H-1} = 0 and n_t = discount v_{t+1}(0) before, and P_H = Q_final (V_H = -x'Q_final x).
// The second moments M_t = E[x_t x_t'] run forward: M_{t+1} = F M_t F' + sigma^2 BB' + W.
// Then J(c) = -tr(P_0 M_0) + v_0(0) + c sum_{t<H} discount^t, and the policy-gradient theorem
// with the Q-function held fixed gives
//   dJ/dK       = -2 sum_t discount^t ((R + B'N_t B) K - B'N_t A) M_t,
//   dJ/dlog_std = -2 sigma^2 sum_t discount^t (tr R + tr(B'N_t B)).
#include "lqr_oracle.h"

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

namespace pgvar {
namespace {

void SetWhy(std::string* why, const std::string& text) {
  if (why != nullptr) *why = text;
}

}  // namespace

LqrOracle::LqrOracle(const LqrDef& def) : def_(WithLqrDefaults(def)) {
  ValidateLqrDef(def_);
  n_ = def_.StateDim();
  m_ = def_.ActionDim();
  horizon_ = def_.horizon;
  gamma_ = def_.discount;
  sigma_ = std::exp(def_.log_std);
  const Eigen::MatrixXd& A = def_.A;
  const Eigen::MatrixXd& B = def_.B;
  const Eigen::MatrixXd& K = def_.K;
  const Eigen::MatrixXd& R = def_.R;
  F_ = A - B * K;
  noise_ = sigma_ * sigma_ * B * B.transpose() + def_.W;
  const Eigen::MatrixXd stage = def_.Q + K.transpose() * R * K;

  tail_.resize(horizon_ + 1);
  tail_[0] = 0.0;
  double gk = 1.0;
  for (int k = 1; k <= horizon_; ++k, gk *= gamma_) tail_[k] = tail_[k - 1] + gk;

  P_.assign(horizon_ + 1, Eigen::MatrixXd());
  N_.assign(horizon_, Eigen::MatrixXd());
  v0_.assign(horizon_ + 1, 0.0);
  P_[horizon_] = def_.Q_final;
  for (int t = horizon_ - 1; t >= 0; --t) {
    const bool last = t == horizon_ - 1;
    N_[t] = last ? def_.Q_final : (gamma_ * P_[t + 1]).eval();
    const Eigen::MatrixXd p = stage + F_.transpose() * N_[t] * F_;
    P_[t] = 0.5 * (p + p.transpose());
    v0_[t] = -sigma_ * sigma_ * R.trace() - (N_[t] * noise_).trace() + (last ? 0.0 : gamma_ * v0_[t + 1]);
  }

  M_.assign(horizon_ + 1, Eigen::MatrixXd());
  M_[0] = def_.x0_cov + def_.x0_mean * def_.x0_mean.transpose();
  for (int t = 0; t < horizon_; ++t) {
    const Eigen::MatrixXd m = F_ * M_[t] * F_.transpose() + noise_;
    M_[t + 1] = 0.5 * (m + m.transpose());
  }

  grad_ = Eigen::VectorXd::Zero(def_.NumParams());
  Eigen::MatrixXd gk_mat = Eigen::MatrixXd::Zero(m_, n_);
  double glog = 0.0;
  double gt = 1.0;
  for (int t = 0; t < horizon_; ++t, gt *= gamma_) {
    const Eigen::MatrixXd btn = B.transpose() * N_[t];
    gk_mat -= 2.0 * gt * (((R + btn * B) * K - btn * A) * M_[t]);
    glog -= 2.0 * sigma_ * sigma_ * gt * (R.trace() + (btn * B).trace());
  }
  for (int i = 0; i < m_; ++i)
    for (int j = 0; j < n_; ++j) grad_[i * n_ + j] = gk_mat(i, j);
  grad_[m_ * n_] = glog;
}

double LqrOracle::Objective(double offset) const {
  return -(P_[0] * M_[0]).trace() + v0_[0] + offset * tail_[horizon_];
}

Eigen::VectorXd LqrOracle::Gradient(double /*offset*/) const { return grad_; }

double LqrOracle::StateValue(int /*t*/, int /*state*/, double /*offset*/) const {
  throw std::logic_error("LqrOracle::StateValue: the LQR state is continuous; use Value()");
}

double LqrOracle::Value(int t, const Eigen::VectorXd& x, double offset) const {
  if (t < 0 || t > horizon_) throw std::out_of_range("LqrOracle::Value: t out of range");
  if (x.size() != n_) throw std::out_of_range("LqrOracle::Value: x has the wrong size");
  return -x.dot(P_[t] * x) + ValueConstant(t, offset);
}

const Eigen::MatrixXd& LqrOracle::ValueMatrix(int t) const {
  if (t < 0 || t > horizon_) throw std::out_of_range("LqrOracle::ValueMatrix: t out of range");
  return P_[t];
}

double LqrOracle::ValueConstant(int t, double offset) const {
  if (t < 0 || t > horizon_) throw std::out_of_range("LqrOracle::ValueConstant: t out of range");
  return v0_[t] + offset * tail_[horizon_ - t];
}

bool LqrOracle::HasOptimalBaseline(std::string* why) const {
  SetWhy(why, "lqr: the exact second moments are not implemented yet");
  return false;
}

double LqrOracle::OptimalBaseline(bool /*reward_to_go*/, double /*offset*/) const {
  throw std::length_error("LqrOracle::OptimalBaseline: not implemented yet");
}

std::optional<Eigen::MatrixXd> LqrOracle::EpisodeCovariance(const EpisodeEstimator& /*e*/,
                                                            std::string* why) const {
  SetWhy(why, "lqr: the exact covariance is not implemented yet");
  return std::nullopt;
}

std::optional<Eigen::VectorXd> LqrOracle::EpisodeMean(const EpisodeEstimator& /*e*/,
                                                      std::string* why) const {
  SetWhy(why, "lqr: the exact second moments are not implemented yet");
  return std::nullopt;
}

}  // namespace pgvar
