#include "engine/materials/material_table.hpp"

#include <cmath>

#include "engine/contact/jkr.hpp"

namespace regocal {

double damping_beta_from_restitution(double e) {
  const double l = std::log(e);
  return l / std::sqrt(l * l + M_PI * M_PI);
}

PairLaw make_pair_law(const Material& a, const Material& b, double restitution, double static_friction,
                      double dynamic_friction, double rolling_friction, double rolling_damping_ratio,
                      double surface_energy_J_m2, RollingModel rolling_model) {
  PairLaw p;
  p.effective_youngs_Pa = 1.0 / ((1 - a.poisson_ratio * a.poisson_ratio) / a.youngs_modulus_Pa +
                                 (1 - b.poisson_ratio * b.poisson_ratio) / b.youngs_modulus_Pa);
  p.effective_shear_Pa = 1.0 / (2 * (2 - a.poisson_ratio) * (1 + a.poisson_ratio) / a.youngs_modulus_Pa +
                                2 * (2 - b.poisson_ratio) * (1 + b.poisson_ratio) / b.youngs_modulus_Pa);
  p.restitution = restitution;
  p.damping_beta = damping_beta_from_restitution(restitution);
  p.tangential_damping_scale = std::sqrt(4.0 * p.effective_shear_Pa / p.effective_youngs_Pa);
  p.static_friction = static_friction;
  p.dynamic_friction = dynamic_friction;
  p.rolling_friction = rolling_friction;
  p.rolling_damping_ratio = rolling_damping_ratio;
  p.rolling = rolling_friction > 0 ? rolling_model : RollingModel::None;
  p.surface_energy_J_m2 = surface_energy_J_m2;
  p.adhesion = surface_energy_J_m2 > 0 ? AdhesionModel::Jkr : AdhesionModel::None;
  p.jkr_radius_coefficient_sqrt_m = jkr_radius_coefficient_sqrt_m(p.effective_youngs_Pa, surface_energy_J_m2);
  p.jkr_adhesion_coefficient_N_m1_5 = jkr_adhesion_coefficient_N_m1_5(p.effective_youngs_Pa, surface_energy_J_m2);
  return p;
}

MaterialTable MaterialTable::from_config(const FieldReader& materials, const FieldReader& pairs) {
  MaterialTable t;
  for (const auto& name : materials.keys()) {
    if (name.empty() || name.find_first_of("-.") != std::string::npos) {
      materials.fail(name, "a material name must be non-empty and contain no '-' or '.'");
    }
    FieldReader m = materials.object(name);
    Material mat;
    mat.name = name;
    mat.density_kg_m3 = m.number("density_kg_m3", closed(1.0, 1e5));
    mat.youngs_modulus_Pa = m.number("youngs_modulus_Pa", closed(1e3, 1e13));
    mat.poisson_ratio = m.number("poisson_ratio", Range{-0.99, 0.5, false, true});
    m.finish();
    t.materials_.push_back(mat);
  }
  if (t.materials_.empty()) materials.fail("", "at least one material is required");
  const int n = t.size();
  t.laws_.assign(n * n, PairLaw{});
  t.defined_.assign(n * n, 0);
  for (const auto& key : pairs.keys()) {
    auto [a_name, b_name] = split_pair_name(pairs.path_of(key), key);
    int a = t.index(a_name, pairs.path_of(key));
    int b = t.index(b_name, pairs.path_of(key));
    if (t.defined_[a * n + b]) pairs.fail(key, "pair defined twice (a-b and b-a are the same pair)");
    FieldReader p = pairs.object_as(key, canonical_pair_name(a_name, b_name));
    double e = p.number("restitution", Range{0.0, 1.0, true, false});
    double mu_s = p.number("sliding_friction", closed(0.0, 10.0));
    double mu_d = p.number("dynamic_friction", closed(0.0, mu_s), mu_s);
    double mu_r = p.number("rolling_friction", closed(0.0, 1.0), 0.0);
    double eta_r = p.number("rolling_damping_ratio", closed(0.0, 1.0), 0.0);
    // Rolling spring stiffness (pair_law.hpp): "epsd" 2.25 k_n mu_r^2 R*^2, "epsd2" k_t R*^2.
    const RollingModel model = p.text("rolling_model", {"epsd", "epsd2"}, "epsd") == "epsd2" ? RollingModel::Epsd2
                                                                                         : RollingModel::Epsd;
    double gamma = p.number("surface_energy_J_m2", closed(0.0, 10.0), 0.0);
    p.finish();
    PairLaw law = make_pair_law(t.materials_[a], t.materials_[b], e, mu_s, mu_d, mu_r, eta_r, gamma, model);
    t.laws_[a * n + b] = law;
    t.laws_[b * n + a] = law;
    t.defined_[a * n + b] = t.defined_[b * n + a] = 1;
  }
  return t;
}

int MaterialTable::index(const std::string& name, const std::string& field) const {
  std::string known;
  for (size_t i = 0; i < materials_.size(); ++i) {
    if (materials_[i].name == name) return static_cast<int>(i);
    known += (known.empty() ? "'" : ", '") + materials_[i].name + "'";
  }
  throw ConfigError(field, "unknown material '" + name + "'; defined materials: " + known);
}

void MaterialTable::require_pair(int a, int b) const {
  if (!has_pair(a, b)) {
    std::string name = canonical_pair_name(materials_[a].name, materials_[b].name);
    throw ConfigError("pairs." + name, "is required: materials '" + materials_[a].name + "' and '" +
                                           materials_[b].name + "' meet in this run");
  }
}

}  // namespace regocal
