// Random sweep of the JKR contact-radius solve (engine/contact/jkr.hpp; docs/benchmarks.md, "The JKR
// solve"): 2e7 cases, R* 0.1-10 mm, E* 1-1000 MPa, gamma 1e-7-0.1 J/m^2, overlap from -d_sep to
// 5 % of R*, warm start 0.1x-10x the root; prints the cases where the warm-started root differs
// from the cold one by more than 1e-13 relative, and the worst difference. Built with the tree:
//   build/bench/jkr_solve_sweep
#include <cmath>
#include <cstdio>
#include <random>

#include "engine/contact/jkr.hpp"

using namespace regocal;

int main() {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(0, 1);
  long bad = 0, n = 0;
  double worst = 0;
  for (int t = 0; t < 20000000; ++t) {
    const double R = 1e-4 * std::pow(10, 2 * u(rng)), E = 1e6 * std::pow(10, 3 * u(rng)), gamma = 1e-7 * std::pow(10, 6 * u(rng));
    const double d_sep = jkr_separation_distance_m(R, E, gamma);
    const double d = -d_sep + (0.05 * R + d_sep) * std::pow(u(rng), 4);
    const double cold = jkr_contact_radius_m(d, R, E, gamma);
    const double start = cold * std::pow(10, 2 * u(rng) - 1);
    const double warm = jkr_contact_radius_m(d, R, E, gamma, start);
    ++n;
    const double rel = std::abs(warm - cold) / cold;
    worst = std::max(worst, rel);
    if (rel > 1e-13) {
      if (bad < 10) std::printf("R %g E %g gamma %g d/d_sep %g start/root %g warm/cold-1 %g\n", R, E, gamma, d / d_sep, start / cold, warm / cold - 1);
      ++bad;
    }
  }
  std::printf("beyond 1e-13: %ld of %ld, worst %g\n", bad, n, worst);
}
