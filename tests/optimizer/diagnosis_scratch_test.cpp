#include <catch2/catch.hpp>
#include <cstdlib>
#include <iostream>
#include "optimizer/diagnosis/diagnosis.hpp"
#include "optimizer/diagnosis/reduced_lab.hpp"
#include "optimizer/diagnosis/twin.hpp"
using namespace regocal;
TEST_CASE("scratch", "[.scratch]") {
  std::string h = std::getenv("H") ? std::getenv("H") : "rolling_resistance";
  double m = std::getenv("M") ? std::atof(std::getenv("M")) : 4.0;
  unsigned long s = std::getenv("S") ? std::atol(std::getenv("S")) : 101;
  double a = 0;
  json j = twin_diagnosis_spec(h, m, s, &a);
  DiagnosisSpec spec = parse_diagnosis_spec(j, ".", JobSpecOptions{false});
  ReducedLabEvaluator ev;
  DiagnosisReport r = diagnose(spec, ev);
  json o = to_json(r);
  std::cout << "achieved " << a << " chi2 " << r.gap_map.chi2 << " dof " << r.gap_map.dof << " selected " << json(r.selected).dump() << "\n";
  for (auto& e : o["effects"]) std::cout << e["name"] << " T=" << e["score"] << " dof=" << e["dof"] << " padj=" << e["p_adjusted"] << " kappa=" << e["absorbed_fraction"] << " dBIC=" << e["delta_bic"] << " " << e["reason"] << " fitted=" << e["fitted"].dump() << "\n";
  std::cout << "incumbent " << o["incumbent"].dump() << "\n";
}
