#include "optimizer/diagnosis/diagnosis_markdown.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace regocal {

namespace {

using nlohmann::json;

// A number with 3 significant digits; null (not finite in the report) prints as "-".
std::string g3(const json& v) {
  if (!v.is_number()) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v.get<double>());
  return buf;
}

std::string yes_no(const json& v) { return v.is_boolean() && v.get<bool>() ? "yes" : "no"; }

// Each effect's signature: the targets its amplitude parameters move most, in sigma_total.
void sensitivity_table(std::ostringstream& o, const json& effects) {
  constexpr size_t kShown = 4;
  bool any = false;
  for (const auto& e : effects) {
    if (!e.contains("sensitivity")) continue;
    for (const auto& s : e.at("sensitivity")) {
      if (!any) o << "\nWhat each effect moves (a step of its parameter from the null, at the incumbent; the " << kShown
                  << " largest shifts, in the target's unit and in sigma_total):\n\n| effect | step | largest shifts |\n|---|---|---|\n";
      any = true;
      std::vector<json> shifts(s.at("shifts").begin(), s.at("shifts").end());
      auto size_of = [](const json& x) { return x.at("shift_sigma").is_number() ? std::abs(x.at("shift_sigma").get<double>()) : 0.0; };
      std::stable_sort(shifts.begin(), shifts.end(), [&](const json& a, const json& b) { return size_of(a) > size_of(b); });
      o << "| " << e.at("name").get<std::string>() << " | " << s.at("parameter").get<std::string>() << " + " << g3(s.at("step")) << " "
        << s.at("unit").get<std::string>() << " |";
      for (size_t k = 0; k < std::min(kShown, shifts.size()); ++k)
        o << (k ? ";" : "") << " " << shifts[k].at("target").get<std::string>() << " " << g3(shifts[k].at("shift")) << " "
          << shifts[k].at("unit").get<std::string>() << " (" << g3(shifts[k].at("shift_sigma")) << " sigma)";
      o << " |\n";
    }
  }
}

void parameters_table(std::ostringstream& o, const json& params) {
  o << "| parameter | value | standard error | unit | at a bound |\n|---|---|---|---|---|\n";
  for (const auto& p : params)
    o << "| " << p.at("name").get<std::string>() << " | " << g3(p.at("value")) << " | " << (p.at("stderr").is_null() ? std::string("not determined") : g3(p.at("stderr"))) << " | "
      << p.at("unit").get<std::string>() << " | " << yes_no(p.at("at_bound")) << " |\n";
}

void gap_table(std::ostringstream& o, const json& gap) {
  o << "| target | group | measured | simulated | unit | sigma_total | z | attribution-weak |\n"
       "|---|---|---|---|---|---|---|---|\n";
  for (const auto& t : gap.at("targets"))
    o << "| " << t.at("name").get<std::string>() << " | " << t.at("group").get<std::string>() << " | " << g3(t.at("measured"))
      << " | " << g3(t.at("simulated")) << " | " << t.at("unit").get<std::string>() << " | " << g3(t.at("sigma_total")) << " | "
      << g3(t.at("z")) << " | " << yes_no(t.at("attribution_weak")) << " |\n";
  o << "\nGlobal chi-square " << g3(gap.at("chi2")) << " on " << gap.at("dof").get<int>() << " degrees of freedom (p "
    << g3(gap.at("p_value")) << "): " << (gap.at("misfit").get<bool>() ? "**the model is rejected**" : "not rejected")
    << ".\n\n| group | targets | chi2 | p | max abs z | flagged |\n|---|---|---|---|---|---|\n";
  for (const auto& g : gap.at("groups"))
    o << "| " << g.at("name").get<std::string>() << " | " << g.at("targets").get<int>() << " | " << g3(g.at("chi2")) << " | "
      << g3(g.at("p_value")) << " | " << g3(g.at("max_abs_z")) << " | " << (g.at("flagged").get<bool>() ? "**yes**" : "no")
      << " |\n";
  o << "\nGroup flag threshold (Bonferroni-corrected p): " << g3(gap.at("group_flag_p_threshold")) << ".\n";
  bool any_trend = false;
  for (const auto& t : gap.at("trends")) {
    if (!any_trend) o << "\n| trend of z against | group | points | slope per unit | t | flagged |\n|---|---|---|---|---|---|\n";
    any_trend = true;
    o << "| " << t.at("covariate").get<std::string>() << " | " << t.at("group").get<std::string>() << " | "
      << t.at("points").get<int>() << " | " << g3(t.at("slope_per_unit")) << " | " << g3(t.at("t")) << " | "
      << yes_no(t.at("flagged")) << " |\n";
  }
  for (const auto& c : gap.at("consistency")) {
    o << "\nCross-experiment consistency of `" << c.at("parameter").get<std::string>() << "`:";
    for (size_t k = 0; k < c.at("experiments").size(); ++k)
      o << " " << c.at("experiments")[k].get<std::string>() << " " << g3(c.at("values")[k]) << " +- "
        << g3(c.at("stderrs")[k]);
    o << " " << c.at("unit").get<std::string>() << " (p " << g3(c.at("p_value")) << "): "
      << (c.at("consistent").get<bool>() ? "consistent" : "**inconsistent**") << ".\n";
  }
}

}  // namespace

std::string diagnosis_markdown(const json& r) {
  std::ostringstream o;
  o << "### Diagnosis: " << r.at("name").get<std::string>() << " (" << r.at("simulant").get<std::string>() << ")\n\n";
  o << "DEM evaluations: " << r.at("evaluations").get<int>() << " requested, " << r.at("cached").get<int>()
    << " served from the run cache.";
  if (r.contains("runs_by_stage") && !r.at("runs_by_stage").empty()) {
    o << " Simulated by stage:";
    const char* sep = " ";
    for (const auto& st : r.at("runs_by_stage")) {
      o << sep << st.at("stage").get<std::string>() << " " << st.at("simulated").get<int>() << " of "
        << st.at("requested").get<int>();
      sep = ", ";
    }
    o << ".";
  }
  o << "\n\n";
  if (r.contains("refits")) {
    o << "Refits: " << r.at("refits").get<std::string>() << " (Jacobians: " << r.value("jacobians", std::string()) << ").";
    if (r.contains("chord_held_from") && r.at("chord_held_from").is_string()) {
      o << " The DEM refused the linear model's step over the DEM-costing coordinates at every length in "
        << r.value("chord_refusals", 0) << " fits; from the last of them (" << r.at("chord_held_from").get<std::string>()
        << ") on, every fit held them (DEM-free steps only).";
    }
    o << "\n\n";
  }
  o << "**Incumbent** (base model" << (r.at("incumbent_calibrated").get<bool>() ? ", calibrated" : ", as given") << "):\n\n";
  parameters_table(o, r.at("incumbent"));
  o << "\n#### Where: the gap map at the incumbent\n\n";
  gap_table(o, r.at("gap_map"));

  o << "\n#### Which: effects ranked by their projected score test\n\n"
       "| effect | level | score | dof | p (adjusted) | absorbed fraction | confounded | refitted | delta BIC | held-out "
       "shrinkage | accepted | why |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& e : r.at("effects")) {
    o << "| " << e.at("name").get<std::string>() << " | " << e.at("level").get<std::string>() << " | " << g3(e.at("score"))
      << " | " << e.at("dof").get<int>() << " | " << g3(e.at("p_adjusted")) << " | " << g3(e.at("absorbed_fraction"))
      << " | " << yes_no(e.at("confounded")) << " | " << yes_no(e.at("refitted")) << " | " << g3(e.at("delta_bic")) << " | "
      << g3(e.at("heldout_shrinkage")) << " | " << (e.at("accepted").get<bool>() ? "**yes**" : "no") << " | "
      << e.at("reason").get<std::string>() << " |\n";
  }
  sensitivity_table(o, r.at("effects"));
  bool any_confounded = false;
  for (const auto& e : r.at("effects")) {
    if (!e.at("confounded").get<bool>() || e.at("separating_experiment").get<std::string>().empty()) continue;
    if (!any_confounded) o << "\nConfounded on this data, and the measurement that would separate each:\n\n";
    any_confounded = true;
    o << "- `" << e.at("name").get<std::string>() << "` (absorbed " << g3(e.at("absorbed_fraction"))
      << "): " << e.at("separating_experiment").get<std::string>() << "\n";
  }
  const json& sel = r.at("selected");
  o << "\n**Selected effects**: " << (sel.empty() ? std::string("none") : "");
  for (size_t k = 0; k < sel.size(); ++k) o << (k ? ", " : "") << "`" << sel[k].get<std::string>() << "`";
  o << ". **Unattributed fraction** of the excess misfit: " << g3(r.at("unattributed_fraction")) << ".\n";
  if (!r.at("final_parameters").empty()) {
    o << "\nFinal parameters:\n\n";
    parameters_table(o, r.at("final_parameters"));
  }
  o << "\n#### How far: held-out targets\n\n";
  if (r.at("holdouts").empty()) o << "No hold-out defined.\n";
  for (const auto& h : r.at("holdouts")) {
    if (h.contains("stopped") && h.at("stopped").is_string()) {
      o << "- " << h.at("name").get<std::string>() << ": not judged, " << h.at("stopped").get<std::string>() << "\n";
      continue;
    }
    const bool transfer = h.value("kind", std::string()) == "transfer";
    o << "- " << h.at("name").get<std::string>() << ": chi2 " << g3(h.at("chi2_base")) << (transfer ? " (the source's base model) -> " : " (base) -> ")
      << g3(h.at("chi2_effect")) << (transfer ? " (the source's final model)" : " (with the selected effects)") << ", shrinkage G = " << g3(h.at("shrinkage"))
      << "; RMSE " << g3(h.at("rmse_before")) << " -> " << g3(h.at("rmse_after")) << " " << h.at("unit").get<std::string>() << "\n";
    if (transfer && h.contains("transferred")) {
      o << "  transferred from the source:";
      for (const auto& f : h.at("transferred")) o << " " << f.at("name").get<std::string>() << " = " << g3(f.at("value")) << " " << f.value("unit", std::string()) << ";";
      o << "\n";
    }
  }
  if (r.contains("gap_map_after") && !r.at("gap_map_after").at("targets").empty() && !sel.empty()) {
    o << "\n#### The gap map after adding the selected effects\n\n";
    gap_table(o, r.at("gap_map_after"));
  }
  if (!r.at("not_applicable").empty()) {
    o << "\nNot applicable to this data:";
    for (const auto& n : r.at("not_applicable")) o << " `" << n.get<std::string>() << "`";
    o << ".\n";
  }
  return o.str();
}

}  // namespace regocal
