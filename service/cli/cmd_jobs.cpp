// regocal jobs list|show|cancel --server URL [--token-file F] [ID] [--state S]
// The calibration jobs of a running `regocal serve`: a table of them, one job as JSON (without
// its plots, which `regocal submit --wait` fetches), or a cancel (the token is needed for it).
#include <cstdio>
#include <iostream>

#include "service/cli/command.hpp"
#include "service/common/api_client.hpp"
#include "service/common/calibration_output.hpp"

namespace regocal::cli {

namespace {

constexpr const char* kUsage = "jobs list|show|cancel --server URL [--token-file F] [ID] [--state S] [--limit N]  (token also from $REGOCAL_TOKEN)";

std::string job_id(const std::vector<std::string>& pos) {
  if (pos.size() != 2) throw UsageError("'jobs " + pos[0] + "' takes exactly one job ID");
  const std::string& id = pos[1];
  if (id.empty() || id.find_first_not_of("0123456789") != std::string::npos) throw UsageError("job ID must be a positive integer, got '" + id + "'");
  return id;
}

// One line per job: id, state, done/budget, best misfit, name.
void print_job_table(const json& list) {
  std::printf("%-6s %-10s %-10s %-12s %s\n", "ID", "STATE", "EVALS", "BEST_MISFIT", "NAME");
  for (const auto& j : list.at("jobs")) {
    const json& p = j.contains("progress") && j["progress"].is_object() ? j["progress"] : json::object();
    std::string evals = p.contains("evaluations_done") ? std::to_string(p.value("evaluations_done", 0)) + "/" + std::to_string(p.value("evaluations_budget", 0)) : "-";
    const json m = p.value("best_misfit", json(nullptr));
    char misfit[32] = "-";
    if (m.is_number()) std::snprintf(misfit, sizeof misfit, "%.4g", m.get<double>());
    std::printf("%-6ld %-10s %-10s %-12s %s\n", j.at("id").get<long>(), j.value("state", std::string("?")).c_str(), evals.c_str(), misfit,
                j["name"].is_string() ? j["name"].get<std::string>().c_str() : "");
  }
}

int jobs_command(const Args& args) {
  ArgParser p(args);
  const std::string server = required(p.option("server"), "--server URL is required (the URL `regocal serve` printed)");
  const auto token_file = p.option("token-file");
  const auto state = p.option("state");
  const int limit = p.integer_option("limit", 50, 1, 1000);
  const auto pos = p.positionals();
  if (pos.empty()) throw UsageError("expected list, show or cancel");
  ApiClient api(server, read_token(token_file));
  const std::string& what = pos[0];
  if (what == "list") {
    if (pos.size() != 1) throw UsageError("'jobs list' takes no job ID");
    std::string path = "/v1/jobs?limit=" + std::to_string(limit);
    if (state) {
      if (state->empty() || state->find_first_not_of("abcdefghijklmnopqrstuvwxyz") != std::string::npos) throw UsageError("--state must be queued, running, succeeded, failed or cancelled");
      path += "&state=" + *state;
    }
    print_job_table(api.get(path));
  } else if (what == "show") {
    std::cout << api.get("/v1/jobs/" + job_id(pos)).dump(2) << "\n";
  } else if (what == "cancel") {
    json j = api.del("/v1/jobs/" + job_id(pos));
    std::cout << "job " << j.at("id").get<long>() << ": " << j.value("state", std::string("?"))
              << (j.value("state", std::string()) == "running" ? " (cancel requested: it stops at its next evaluation boundary)" : "") << "\n";
  } else {
    throw UsageError("unknown jobs action '" + what + "'; expected list, show or cancel");
  }
  return 0;
}

const Command command("jobs", kUsage, jobs_command);

}  // namespace

}  // namespace regocal::cli
