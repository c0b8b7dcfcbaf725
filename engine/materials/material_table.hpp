#pragma once
// Materials (per body: particles, plates, pins, cylinders each name one) and the table of pair
// laws between them. A pair is the same whichever order its names are written in; every pair that
// can meet in a run must be defined, and an undefined one is an error naming `pairs.a-b`.
#include <string>
#include <vector>

#include "engine/config/config_reader.hpp"
#include "engine/contact/pair_law.hpp"

namespace regocal {

struct Material {
  std::string name;
  double density_kg_m3 = 0;
  double youngs_modulus_Pa = 0;
  double poisson_ratio = 0;
  double shear_modulus_Pa() const { return youngs_modulus_Pa / (2.0 * (1.0 + poisson_ratio)); }
};

class MaterialTable {
 public:
  // Reads `materials` and `pairs` (FieldReaders on those objects); errors name the field.
  static MaterialTable from_config(const FieldReader& materials, const FieldReader& pairs);

  int index(const std::string& name, const std::string& field) const;  // throws ConfigError on `field`
  const Material& material(int i) const { return materials_[i]; }
  int size() const { return static_cast<int>(materials_.size()); }
  bool has_pair(int a, int b) const { return defined_[a * size() + b]; }
  const PairLaw& pair(int a, int b) const { return laws_[a * size() + b]; }
  // Throws ConfigError on `pairs.<a>-<b>` when the pair is not defined.
  void require_pair(int a, int b) const;

 private:
  std::vector<Material> materials_;
  std::vector<PairLaw> laws_;
  std::vector<char> defined_;
};

// Combines two materials' elastic constants and the pair's properties into a PairLaw.
PairLaw make_pair_law(const Material& a, const Material& b, double restitution, double static_friction,
                      double dynamic_friction, double rolling_friction, double rolling_damping_ratio,
                      double surface_energy_J_m2, RollingModel rolling_model = RollingModel::Epsd);

}  // namespace regocal
