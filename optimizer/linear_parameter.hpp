#pragma once
// A parameter on which some results depend linearly (Archard wear: the wear volume and mass change
// are k * W / H at a given shear work W, so they scale as field(k) = field(k0) * k / k0). Such a
// parameter is solved in closed form instead of being searched by DEM runs.
#include <Eigen/Dense>

namespace regocal {

// The sums of the closed-form weighted fit of a scale a in min sum_j ((a f_j - t_j) / s_j)^2:
// a = sft / sff, var(a) = 1 / sff. One accumulator for the calibration's profiled misfit and the
// solve below, so both add the same terms in the same order.
struct ScaleFitSums {
  double sff = 0.0;  // sum f^2 / s^2
  double sft = 0.0;  // sum f t / s^2
  void add(double f, double t, double s) {
    const double w = 1.0 / (s * s);
    sff += w * f * f;
    sft += w * f * t;
  }
};

struct LinearSolution {
  double value = 0.0;      // k, clipped into the bounds
  double stderr_ = 0.0;    // standard error of k from the weighted fit
  double unclipped = 0.0;  // the unconstrained least-squares k
  bool clipped = false;
};

// Weighted least squares for k given fields simulated at k0:
//   minimise sum_j ((f_j k / k0 - t_j) / s_j)^2  =>  k / k0 = sum(f t / s^2) / sum(f^2 / s^2),
//   var(k) = k0^2 / sum(f^2 / s^2).
// Since the misfit is a parabola in k, clipping to [lo, hi] gives the bounded minimum.
// Throws std::invalid_argument when every f_j is zero (k is then not determined).
LinearSolution solve_linear_parameter(const Eigen::VectorXd& fields_at_k0, const Eigen::VectorXd& targets,
                                      const Eigen::VectorXd& sigmas, double k0, double lo, double hi);

}  // namespace regocal
