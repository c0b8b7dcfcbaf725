#include "engine/liggghts/liggghts_deck.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <vector>

#include "engine/core/errors.hpp"
#include "engine/core/format_number.hpp"
#include "engine/core/version.hpp"
#include "engine/experiments/stage_runner.hpp"

namespace regocal {

namespace {

// Every number goes into the deck with 17 significant digits: the deck runs the config's values.
std::string num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

long steps_for(double time_s, double dt_s) { return std::max(1L, std::lround(std::ceil(time_s / dt_s - 1e-9))); }

// Atom types: 1 = the particles' material, then the tube's and the plate's if they differ.
struct Types {
  std::vector<int> material;  // material index of type t + 1
  int of(int m) const {
    for (std::size_t t = 0; t < material.size(); ++t)
      if (material[t] == m) return static_cast<int>(t) + 1;
    return 0;
  }
};

Types types_of(const ReposeConfig& c) {
  Types t;
  for (int m : {c.setup.particles.material, c.cylinder_material, c.plate_material}) {
    if (!t.of(m)) t.material.push_back(m);
  }
  return t;
}

std::string pair_field(const ReposeConfig& c, int a, int b, const std::string& key) {
  return "pairs." + canonical_pair_name(c.setup.materials.material(a).name, c.setup.materials.material(b).name) + "." + key;
}

// One peratomtypepair matrix; pairs that never meet (tube-plate) get `unused`.
template <class Get>
std::string type_pair_matrix(const ReposeConfig& c, const Types& t, const std::string& property, Get get, double unused) {
  const int n = static_cast<int>(t.material.size());
  std::ostringstream o;
  o << "fix p_" << property << " all property/global " << property << " peratomtypepair " << n;
  for (int i = 0; i < n; ++i) {
    o << " &\n   ";
    for (int j = 0; j < n; ++j) {
      const int a = t.material[i], b = t.material[j];
      o << ' ' << num(c.setup.materials.has_pair(a, b) ? get(c.setup.materials.pair(a, b)) : unused);
    }
  }
  o << '\n';
  return o.str();
}

// The contact model of the particles against material `m` (a pair style or a wall fix).
std::string contact_model(const ReposeConfig& c, int m) {
  const PairLaw& law = c.setup.materials.pair(c.setup.particles.material, m);
  std::string s = "model hertz tangential history";
  if (law.rolling == RollingModel::Epsd) s += " rolling_friction epsd";
  if (law.rolling == RollingModel::Epsd2) s += " rolling_friction epsd2";
  return s;
}

bool is_prime(std::int64_t n) {
  if (n < 2) return false;
  for (std::int64_t d = 2; d * d <= n; ++d)
    if (n % d == 0) return false;
  return true;
}

// A settling stage: the criterion is first tested after `min_s`, then every check interval, until
// `max_s`; it prints REGOCAL begin/end lines (end: met 1|0, the value reached).
std::string settling_block(const std::string& name, double min_s, double max_s, double ke_J, double dt_s,
                           double already_s = 0) {
  const long first = std::max(1L, steps_for(min_s - already_s, dt_s));
  const long chunk = steps_for(kDefaultStageCheckInterval_s, dt_s);
  const long checks = std::max(0L, steps_for(std::max(0.0, max_s - min_s), chunk * dt_s));
  std::ostringstream o;
  o << "# ---- " << name << ": settle until the kinetic energy per particle < " << num(ke_J) << " J, tested from "
    << num(min_s) << " s every " << num(chunk * dt_s) << " s, at most " << num(max_s) << " s\n"
    << "run " << first << " post no\n"
    << "if \"${keatom} < " << num(ke_J) << "\" then \"jump SELF " << name << "_met\"\n"
    << "variable it loop " << checks << "\n"
    << "label " << name << "_loop\n"
    << "run " << chunk << " pre no post no\n"
    << "if \"${keatom} < " << num(ke_J) << "\" then \"variable it delete\" \"jump SELF " << name << "_met\"\n"
    << "next it\n"
    << "jump SELF " << name << "_loop\n"
    << "print \"REGOCAL end " << name << " met 0 time_s $(time) step $(step) value ${keatom}\"\n"
    << "jump SELF " << name << "_done\n"
    << "label " << name << "_met\n"
    << "print \"REGOCAL end " << name << " met 1 time_s $(time) step $(step) value ${keatom}\"\n"
    << "label " << name << "_done\n";
  return o.str();
}

}  // namespace

void require_liggghts_can_express(const ReposeConfig& c) {
  const MaterialTable& mt = c.setup.materials;
  const int p = c.setup.particles.material;
  for (int m : {p, c.cylinder_material, c.plate_material}) {
    const PairLaw& law = mt.pair(p, m);
    if (law.surface_energy_J_m2 > 0) {
      throw ConfigError(pair_field(c, p, m, "surface_energy_J_m2"),
                        "is " + format_number(law.surface_energy_J_m2) +
                            " J/m^2, but the liggghts engine has no JKR adhesion (LIGGGHTS-PUBLIC's cohesion model is "
                            "SJKR, a different law); allowed with \"engine\": \"liggghts\": 0 or absent. Use the embedded "
                            "engine for adhesion");
    }
    if (law.dynamic_friction != law.static_friction) {
      throw ConfigError(pair_field(c, p, m, "dynamic_friction"),
                        "differs from sliding_friction, but LIGGGHTS has one Coulomb coefficient; with \"engine\": "
                        "\"liggghts\" it must equal sliding_friction (or be absent)");
    }
    if (law.rolling == RollingModel::Epsd2 && law.rolling_damping_ratio > 0) {
      throw ConfigError(pair_field(c, p, m, "rolling_damping_ratio"),
                        "is " + format_number(law.rolling_damping_ratio) +
                            ", but LIGGGHTS' epsd2 rolling model has no viscous damping; with \"engine\": \"liggghts\" "
                            "use 0, or rolling_model \"epsd\" (whose damping LIGGGHTS has)");
    }
  }
  if (c.setup.particles.sizes.min_radius_m() != c.setup.particles.sizes.max_radius_m()) {
    throw ConfigError("particles.size_distribution.kind",
                      "the liggghts engine writes monodisperse decks only; allowed with \"engine\": \"liggghts\": "
                      "\"monodisperse\"");
  }
}

std::int64_t liggghts_seed(std::uint64_t seed) {
  std::int64_t n = 10007 + 1009 * static_cast<std::int64_t>(seed);
  while (!is_prime(n)) ++n;
  return n;
}

std::string cylinder_shell_stl(double radius_m, double height_m, int facets, int rings) {
  const double rv = radius_m / std::cos(M_PI / facets);
  std::ostringstream o;
  o << "solid tube\n";
  auto vertex = [&](int k, int ring) {
    const double a = 2 * M_PI * k / facets;
    return std::array<double, 3>{rv * std::cos(a), rv * std::sin(a), height_m * ring / rings};
  };
  auto facet = [&](const std::array<double, 3>& a, const std::array<double, 3>& b, const std::array<double, 3>& d) {
    // inward normal of the facet between a and b (towards the axis)
    const double mx = 0.5 * (a[0] + b[0]), my = 0.5 * (a[1] + b[1]);
    const double l = std::hypot(mx, my);
    o << " facet normal " << num(-mx / l) << ' ' << num(-my / l) << " 0\n  outer loop\n";
    for (const auto* v : {&a, &b, &d}) o << "   vertex " << num((*v)[0]) << ' ' << num((*v)[1]) << ' ' << num((*v)[2]) << '\n';
    o << "  endloop\n endfacet\n";
  };
  for (int ring = 0; ring < rings; ++ring) {
    for (int k = 0; k < facets; ++k) {
      const auto a = vertex(k, ring), b = vertex(k + 1, ring), a2 = vertex(k, ring + 1), b2 = vertex(k + 1, ring + 1);
      facet(a, b, b2);
      facet(a, b2, a2);
    }
  }
  o << "endsolid tube\n";
  return o.str();
}

LiggghtsDeck write_liggghts_repose_deck(const ReposeConfig& c, const std::string& tube_file, const std::string& dump_file) {
  require_liggghts_can_express(c);
  const Types t = types_of(c);
  const MaterialTable& mt = c.setup.materials;
  const double r = c.setup.particles.sizes.max_radius_m();
  const double R = c.cylinder_radius_m;
  const double dt = c.setup.settings.time_step_s;
  const Vec3 g = c.setup.settings.gravity_m_s2;
  const double g_mag = std::sqrt(g.x * g.x + g.y * g.y + g.z * g.z);
  const double insert_top = repose_insert_top_m(c);
  LiggghtsDeck deck;
  deck.seed = liggghts_seed(c.setup.seed);
  deck.max_lift_m = c.lift_speed_m_s * c.lift_max_time_s;
  const double half = 1.2 * c.plate_radius_m;
  const double ztop = std::max(insert_top + 2 * r, c.cylinder_height_m + deck.max_lift_m + 2 * r);
  const long out_steps = steps_for(c.setup.output.interval_s, dt);
  bool any_epsd = false;
  for (int m : t.material) any_epsd = any_epsd || mt.pair(c.setup.particles.material, m).rolling == RollingModel::Epsd;

  const double facet_width = 2 * M_PI * R / 72;
  deck.tube_stl = cylinder_shell_stl(R, c.cylinder_height_m, 72, std::max(1, static_cast<int>(std::lround(c.cylinder_height_m / (3 * facet_width)))));

  std::ostringstream o;
  o << "# Cylinder-lift angle of repose, written by " << kEngineVersion << " (engine/liggghts/liggghts_deck.cpp)\n"
    << "# from a repose config run with \"engine\": \"liggghts\". Stages as the embedded engine's\n"
    << "# (engine/experiments/repose.cpp): fill, strike off, lift, rest. Types:";
  for (std::size_t i = 0; i < t.material.size(); ++i) o << ' ' << i + 1 << " = " << mt.material(t.material[i]).name;
  o << "\natom_style granular\natom_modify map array\nboundary f f f\nnewton off\ncommunicate single vel yes\nunits si\n"
    << "soft_particles yes\nhard_particles yes\n"  // LIGGGHTS refuses E outside 5e6..1e9 Pa in SI units without them
    << "processors * * 1\n"    // the bed settles to the bottom: split the ranks horizontally only
    << "region domain block " << num(-half) << ' ' << num(half) << ' ' << num(-half) << ' ' << num(half) << ' '
    << num(-r) << ' ' << num(ztop) << " units box\n"
    << "create_box " << t.material.size() << " domain\n"
    << "neighbor " << num(c.setup.settings.skin_m) << " bin\nneigh_modify delay 0\n";
  o << "fix p_E all property/global youngsModulus peratomtype";
  for (int m : t.material) o << ' ' << num(mt.material(m).youngs_modulus_Pa);
  o << "\nfix p_nu all property/global poissonsRatio peratomtype";
  for (int m : t.material) o << ' ' << num(mt.material(m).poisson_ratio);
  o << '\n'
    << type_pair_matrix(c, t, "coefficientRestitution", [](const PairLaw& l) { return l.restitution; }, 0.5)
    << type_pair_matrix(c, t, "coefficientFriction", [](const PairLaw& l) { return l.static_friction; }, 0.0)
    << type_pair_matrix(c, t, "coefficientRollingFriction", [](const PairLaw& l) { return l.rolling_friction; }, 0.0);
  if (any_epsd) {
    o << type_pair_matrix(c, t, "coefficientRollingViscousDamping", [](const PairLaw& l) { return l.rolling_damping_ratio; }, 0.0);
  }
  const int tube_type = t.of(c.cylinder_material), plate_type = t.of(c.plate_material);
  o << "pair_style gran " << contact_model(c, c.setup.particles.material) << "\npair_coeff * *\n"
    << "timestep " << num(dt) << '\n'
    << "fix gravity all gravity " << num(g_mag) << " vector " << num(g.x / g_mag) << ' ' << num(g.y / g_mag) << ' '
    << num(g.z / g_mag) << '\n'
    << "fix plate all wall/gran " << contact_model(c, c.plate_material) << " primitive type " << plate_type << " zplane 0.0\n"
    << "fix tube_fill all wall/gran " << contact_model(c, c.cylinder_material) << " primitive type " << tube_type
    << " zcylinder " << num(R) << " 0.0 0.0\n"
    << "fix pts all particletemplate/sphere 15485863 atom_type 1 density constant " << num(c.setup.particles.density_kg_m3)
    << " radius constant " << num(r) << '\n'
    << "fix pdd all particledistribution/discrete 15485867 1 pts 1.0\n"
    // all_in: whole spheres inside, so centres in r <= R - r, r <= z <= insert_top (ours)
    << "region ins cylinder z 0.0 0.0 " << num(R) << " 0.0 " << num(insert_top + r) << " units box\n"
    << "fix ins all insert/pack seed " << deck.seed << " distributiontemplate pdd insert_every once overlapcheck yes "
    << "all_in yes particles_in_region " << c.setup.particles.count << " region ins ntry_mc 10000000\n"
    << "fix integrate all nve/sphere\n"
    << "compute ke all ke\ncompute erot all erotate/sphere\ncompute rad all property/atom radius\n"
    << "variable top atom z+c_rad\ncompute heaptop all reduce max v_top\n"
    << "thermo_style custom step time atoms cpu\nthermo " << out_steps << "\nthermo_modify lost ignore norm no\n"
    << "print \"REGOCAL begin fill time_s $(time) step $(step)\"\n"
    << "run 1 post no\n"
    << "print \"REGOCAL inserted $(atoms)\"\n"
    << "variable keatom equal (c_ke+c_erot)/atoms\n"
    << "thermo_style custom step time atoms v_keatom c_heaptop cpu\nthermo_modify lost ignore norm no\n";
  const double fall_s = std::sqrt(2 * insert_top / -g.z);
  o << settling_block("fill", fall_s + kFillLandingMargin_s, c.fill_max_time_s, c.fill_ke_J, dt, dt)
    << "# strike off every particle whose centre is above fill height - r (the lab levels the top)\n"
    << "region above block INF INF INF INF " << num(c.fill_height_m - r) << " INF units box\n"
    << "delete_atoms region above\nrun 0 post no\n"
    << "print \"REGOCAL column atoms $(atoms) top_m $(c_heaptop)\"\n";
  const long lift_chunk = steps_for(kLiftCheckInterval_s, dt);
  const long lift_checks = steps_for(c.lift_max_time_s, lift_chunk * dt);
  o << "# ---- lift: the tube (STL mesh) rises at " << num(c.lift_speed_m_s) << " m/s until its rim clears the heap by "
    << num(c.lift_clearance_m) << " m, tested every " << num(lift_chunk * dt) << " s\n"
    << "unfix tube_fill\n"
    << "fix tube_mesh all mesh/surface file " << tube_file << " type " << tube_type << '\n'
    << "fix tube all wall/gran " << contact_model(c, c.cylinder_material) << " mesh n_meshes 1 meshes tube_mesh\n"
    << "fix lift all move/mesh mesh tube_mesh linear 0.0 0.0 " << num(c.lift_speed_m_s) << '\n'
    << "print \"REGOCAL begin lift time_s $(time) step $(step)\"\n"
    << "variable lift0 equal $(step)\n"
    << "variable rim equal " << num(c.lift_speed_m_s * dt) << "*(step-${lift0})\n"
    << "variable clearance equal v_rim-c_heaptop\n"
    << "run 0 post no\n"
    << "variable it loop " << lift_checks << "\n"
    << "label lift_loop\n"
    << "run " << lift_chunk << " pre no post no\n"
    << "if \"${clearance} > " << num(c.lift_clearance_m) << "\" then \"variable it delete\" \"jump SELF lift_met\"\n"
    << "next it\njump SELF lift_loop\n"
    << "print \"REGOCAL end lift met 0 time_s $(time) step $(step) value ${clearance} rim_m ${rim}\"\n"
    << "jump SELF lift_done\n"
    << "label lift_met\n"
    << "print \"REGOCAL end lift met 1 time_s $(time) step $(step) value ${clearance} rim_m ${rim}\"\n"
    << "label lift_done\n"
    << "unfix lift\nunfix tube\nunfix tube_mesh\n"
    << "print \"REGOCAL begin rest time_s $(time) step $(step)\"\n"
    << settling_block("rest", kRestMinTime_s, c.rest_max_time_s, c.rest_ke_J, dt)
    << "# remove what left the plate (ours drops it as it falls off the plate's edge)\n"
    << "region offplate cylinder z 0.0 0.0 " << num(c.plate_radius_m) << " INF INF side out units box\n"
    << "delete_atoms region offplate\n"
    << "dump final all custom 1 " << dump_file << " id x y z radius vx vy vz\n"
    << "dump_modify final sort id format \"%d %.9e %.9e %.9e %.9e %.9e %.9e %.9e\"\n"
    << "run 0 post no\nundump final\n"
    << "print \"REGOCAL final atoms $(atoms) time_s $(time) step $(step) keatom_J ${keatom}\"\n";
  deck.input = o.str();
  return deck;
}

}  // namespace regocal
