// IsValid of the loop and GP fit options: every field out of its range is refused with its name,
// its allowed range and the value given; run_bayes_loop and GaussianProcess::fit throw ConfigError
// naming it instead of clamping.
#include <catch2/catch.hpp>

#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "engine/config/config_reader.hpp"
#include "optimizer/bayes_loop.hpp"
#include "optimizer/gp.hpp"

using namespace regocal;

namespace {

template <typename Options>
struct BadOption {
  std::string field;
  std::string range_words;  // part of the allowed range the error must state
  std::function<void(Options&)> spoil;
};

const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

std::vector<BadOption<GpFitOptions>> bad_gp_options() {
  return {
      {"restarts", ">= 0", [](GpFitOptions& o) { o.restarts = -1; }},
      {"min_length_scale", "> 0", [](GpFitOptions& o) { o.min_length_scale = 0.0; }},
      {"min_length_scale", "> 0", [](GpFitOptions& o) { o.min_length_scale = kNaN; }},
      {"max_length_scale", ">= min_length_scale", [](GpFitOptions& o) { o.max_length_scale = 0.01; }},
      {"max_length_scale", "finite", [](GpFitOptions& o) { o.max_length_scale = kInf; }},
      {"min_noise_variance", "> 0", [](GpFitOptions& o) { o.min_noise_variance = -1e-10; }},
      {"max_noise_variance", ">= min_noise_variance", [](GpFitOptions& o) { o.max_noise_variance = 1e-12; }},
      {"min_signal_variance", "> 0", [](GpFitOptions& o) { o.min_signal_variance = 0.0; }},
      {"max_signal_variance", ">= min_signal_variance", [](GpFitOptions& o) { o.max_signal_variance = 1e-3; }},
  };
}

std::vector<BadOption<LoopOptions>> bad_loop_options() {
  return {
      {"budget", ">= 1", [](LoopOptions& o) { o.budget = 0; }},
      {"initial_points", ">= 0", [](LoopOptions& o) { o.initial_points = -1; }},
      {"batch_size", ">= 1", [](LoopOptions& o) { o.batch_size = 0; }},
      {"stall_iterations", ">= 1", [](LoopOptions& o) { o.stall_iterations = 0; }},
      {"stall_tolerance", ">= 0", [](LoopOptions& o) { o.stall_tolerance = -0.1; }},
      {"stall_tolerance", ">= 0", [](LoopOptions& o) { o.stall_tolerance = kNaN; }},
      {"noise_replicates", ">= 0", [](LoopOptions& o) { o.noise_replicates = -2; }},
      {"noise_remeasure_distance", ">= 0", [](LoopOptions& o) { o.noise_remeasure_distance = -0.15; }},
      {"noise_variance[1]", ">= 0", [](LoopOptions& o) { o.noise_variance = Eigen::Vector2d(0.1, -0.1); }},
      {"mc_samples", "even number >= 2", [](LoopOptions& o) { o.mc_samples = 1; }},
      {"mc_samples", "even number >= 2", [](LoopOptions& o) { o.mc_samples = 255; }},
      {"confidence", "> 0", [](LoopOptions& o) { o.confidence = 0.0; }},
      {"gp.min_length_scale", "> 0", [](LoopOptions& o) { o.gp.min_length_scale = -0.1; }},
      {"gp.restarts", ">= 0", [](LoopOptions& o) { o.gp.restarts = -3; }},
  };
}

// A one-dimensional problem that must never be evaluated (the options are refused first).
LoopProblem never_evaluated() {
  LoopProblem p;
  p.dimension = 1;
  p.outputs = 1;
  p.evaluate = [](const std::vector<Eigen::VectorXd>&) -> std::vector<Observation> {
    FAIL("evaluated despite invalid options");
    return {};
  };
  return p;
}

// Every bad option makes IsValid false, naming the field, its allowed range and the value given.
template <typename Options>
void check_each_is_refused(const std::vector<BadOption<Options>>& bad_options) {
  for (const auto& bad : bad_options) {
    Options o;
    bad.spoil(o);
    std::string error, field;
    INFO(bad.field);
    CHECK_FALSE(o.IsValid(&error, &field));
    CHECK(field == bad.field);
    CHECK(error.rfind(bad.field + " must be ", 0) == 0);
    CHECK(error.find(bad.range_words) != std::string::npos);
    CHECK(error.find(", got ") != std::string::npos);
    CHECK_FALSE(o.IsValid(nullptr));
  }
}

// Every bad option makes `use` throw a ConfigError naming the field and its range.
template <typename Options>
void check_each_throws(const std::vector<BadOption<Options>>& bad_options, const std::function<void(const Options&)>& use) {
  for (const auto& bad : bad_options) {
    Options o;
    bad.spoil(o);
    INFO(bad.field);
    try {
      use(o);
      FAIL("no ConfigError");
    } catch (const ConfigError& e) {
      CHECK(e.field() == bad.field);
      CHECK(std::string(e.what()).find(bad.range_words) != std::string::npos);
    }
  }
}

}  // namespace

TEST_CASE("options: the defaults of the loop and the GP fit are valid", "[options]") {
  std::string error = "untouched", field = "untouched";
  CHECK(GpFitOptions{}.IsValid(&error, &field));
  CHECK(LoopOptions{}.IsValid(&error, &field));
  CHECK(error == "untouched");
  CHECK(field == "untouched");
  CHECK(LoopOptions{}.IsValid(nullptr));
}

TEST_CASE("options: GpFitOptions::IsValid names each field out of range", "[options][gp]") {
  check_each_is_refused(bad_gp_options());
}

TEST_CASE("options: GaussianProcess::fit refuses invalid options with a ConfigError naming the field", "[options][gp]") {
  Eigen::MatrixXd X(3, 1);
  X << 0.1, 0.5, 0.9;
  Eigen::VectorXd y(3);
  y << 1.0, 2.0, 1.5;
  check_each_throws<GpFitOptions>(bad_gp_options(), [&](const GpFitOptions& o) {
    GaussianProcess gp(Eigen::VectorXd::Zero(1), Eigen::VectorXd::Ones(1));
    gp.fit(X, y, Eigen::VectorXd(), o);
  });
}

TEST_CASE("options: LoopOptions::IsValid names each field out of range", "[options][loop]") {
  check_each_is_refused(bad_loop_options());
}

TEST_CASE("options: run_bayes_loop refuses invalid options before any evaluation, instead of clamping", "[options][loop]") {
  check_each_throws<LoopOptions>(bad_loop_options(), [](const LoopOptions& o) { run_bayes_loop(never_evaluated(), o); });
}

TEST_CASE("options: the first field out of range is the one reported", "[options][loop]") {
  LoopOptions o;
  o.batch_size = 0;
  o.confidence = -1.0;
  o.gp.restarts = -1;
  std::string error, field;
  CHECK_FALSE(o.IsValid(&error, &field));
  CHECK(field == "batch_size");
  CHECK(error == "batch_size must be >= 1 (points per iteration), got 0");
}
