// The sweep's CSV (service/common/sweep.hpp) with a point whose run failed: the row carries the
// error and no numbers, and the file is written (it used to throw "cannot use value() with null").
#include <fstream>
#include <sstream>

#include "service/common/sweep.hpp"
#include "service_test_support.hpp"

using namespace regocal;
using regocal::test::ScratchDir;

TEST_CASE("a sweep with a failed point writes its CSV with the error in that row", "[service][sweep]") {
  ScratchDir dir;
  SweepSpec spec;
  spec.param = "pairs.lhs1-lhs1.sliding_friction";
  spec.values = {0.3, 0.6};
  SweepPoint ok;
  ok.value = 0.3;
  ok.seed = 1;
  ok.result = {{"valid", true}, {"angles_deg", {{"h_over_r", 21.5}}}, {"steps", 100}};
  SweepPoint failed;
  failed.value = 0.6;
  failed.seed = 1;
  failed.error = "blow-up at step 12, particle 3";
  const std::string path = dir.file("sweep.csv");
  write_sweep_csv(path, spec, {ok, failed});
  write_sweep_svgs(dir.file(""), spec, {ok, failed});
  std::ifstream in(path);
  std::string header, row1, row2;
  std::getline(in, header);
  std::getline(in, row1);
  std::getline(in, row2);
  CHECK(row1.rfind("0.3,1,1,", 0) == 0);
  CHECK_THAT(row1, Catch::Contains("21.5"));
  CHECK(row2.rfind("0.6,1,0,", 0) == 0);
  CHECK_THAT(row2, Catch::EndsWith(",0,blow-up at step 12; particle 3"));
}
