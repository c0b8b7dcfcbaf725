#pragma once
// The seed's response laws of the angle of repose (section 4.4.2), fitted with Ceres:
//   eq 4.1 (friction)       phi(mu) = L / (1 + exp(-k (mu - mu_i))) + phi0
//                           seed: L = 41.22 deg, k = 6.11, mu_i = 0.12, phi0 = 1.88 deg, R^2 = 0.981
//   eq 4.2 (surface energy) phi(E) = a E + b
//                           seed: a = 272.61 deg per mJ/m^2, b = 30.32 deg, R^2 = 0.9821
// Standard errors come from ceres::Covariance scaled by the residual variance SSR / (n - p)
// (the points carry no stated uncertainty, so their scatter about the law estimates it).
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace regocal {

struct LawFit {
  std::string law;                     // "logistic_eq_4_1" or "linear_eq_4_2"
  std::vector<std::string> names;      // parameter names, with units
  std::vector<double> values, stderrs; // stderr NaN when the covariance is not defined
  double r_squared = 0.0;              // 1 - SSR / SST
  double rms_residual = 0.0;           // sqrt(SSR / n), in the unit of the response
  int points = 0;
  bool converged = false;
  std::string note;                    // e.g. why a stderr is missing
  double value(const std::string& name) const;
  double stderr_of(const std::string& name) const;
  nlohmann::json to_json() const;
};

// phi(mu) of eq 4.1 with parameters {L_deg, k, mu_i, phi0_deg}.
double logistic_law(double mu, double L_deg, double k, double mu_i, double phi0_deg);

// Needs at least 5 points (4 parameters + 1 degree of freedom) over at least 4 distinct mu;
// throws std::invalid_argument otherwise or for non-finite data. Several starts, best kept.
LawFit fit_logistic_law(const std::vector<double>& mu, const std::vector<double>& phi_deg);

// phi = a x + b; x in the caller's unit (the seed uses E in mJ/m^2). At least 3 points, 2 distinct x.
LawFit fit_linear_law(const std::vector<double>& x, const std::vector<double>& phi_deg);

}  // namespace regocal
