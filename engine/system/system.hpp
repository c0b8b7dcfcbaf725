#pragma once
// The DEM system: particles, walls, the material-pair table and the time integrator.
//
// One step (velocity Verlet, second order for translation and rotation):
//   v += F/m dt/2, w += T/I dt/2;  x += v dt;  walls move;  (re-list if needed);  F, T = forces(x, v, w);
//   v += F/m dt/2, w += T/I dt/2;  safety checks.
// Forces are computed in two passes over particles (no atomics, no per-thread partial sums): pass 1
// computes each listed pair once and adds it to its first particle, leaving the reaction in a per-pair
// buffer; pass 2 gathers reactions, walls and gravity per particle in a fixed order. The result is
// bitwise independent of the number of threads (tests/engine/system_test.cpp, "results are bitwise
// identical ..."). The passes live in files named for what they hold: pair_forces.cpp,
// wall_forces.cpp (planes, cylinders), mesh_contact_slots.cpp (meshes), safety_checks.cpp.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "engine/contact/contact_lanes.hpp"
#include "engine/materials/material_table.hpp"
#include "engine/neighbor/neighbor_list.hpp"
#include "engine/particles/particles.hpp"
#include "engine/system/mesh_contact_slots.hpp"
#include "engine/walls/cylinder.hpp"
#include "engine/walls/plane.hpp"
#include "engine/walls/triangle_mesh.hpp"
#include "engine/wear/archard.hpp"

namespace regocal {

// Gravity when a config gives none: the Earth's, where the seed's lab tests were run (its value,
// 9.81 m/s^2; a lunar run sets gravity_m_s2 to (0, 0, -1.62)).
inline constexpr double kLabGravity_m_s2 = 9.81;

struct SystemSettings {
  Vec3 gravity_m_s2{0, 0, -kLabGravity_m_s2};
  double time_step_s = 0;          // set from the Rayleigh criterion by the caller (time_step.hpp)
  double skin_m = 0;               // Verlet skin; 0 = half the largest radius
  double max_overlap_fraction = 0.5;  // of the smaller radius; beyond it the run stops
  double max_speed_m_s = 100.0;       // beyond it the run stops (a particle escaping at huge speed)
  int threads = 1;
  // The contact law of particle pairs four contacts at a time (engine/contact/contact_lanes.hpp);
  // false computes every pair with the scalar law. The results are the same bits either way
  // (tests/engine/contact_lanes_test.cpp): the switch exists so that tests and regocal_bench can
  // compare the two in one binary.
  bool four_lane_contacts = true;

  // False, with the reason in `why` (may be null), for settings the integrator cannot run with:
  // gravity not finite, time_step_s not positive and finite, skin_m negative or not finite,
  // max_overlap_fraction outside (0, 1], max_speed_m_s not positive, threads < 1. (In the spirit
  // of Ceres' Solver::Options::IsValid; System's constructor throws ConfigError with the reason.)
  bool is_valid(std::string* why) const;
};

// A rigid triangle-mesh wall. It moves at `mesh.velocity_m_s`, or, when load controlled, vertically
// under an applied force with a linear dashpot (the pin of the pin-on-disc test: seed 4.4.3).
struct MeshWall {
  TriangleMesh mesh;
  int material = 0;
  bool one_sided = true;
  bool wear_enabled = false;
  WearModel wear_model;
  WearState wear;
  // Load control along z: m dv/dt = F_contact_z + F_applied_z - c v_z - m g (mass > 0 enables it).
  bool load_controlled = false;
  double applied_force_z_N = 0;   // e.g. -p A for a pin pressed down
  double dashpot_N_s_m = 0;
  double mass_kg = 0;
  bool gravity_on_mesh = false;
  // Measured at the last step: total contact force and tangential force of the particles on the mesh.
  Vec3 contact_force_N;
  double contact_count = 0;
  double displacement_z_m = 0;  // accumulated load-controlled motion

  // False, with the reason in `why` (may be null), when load control is on without a positive,
  // finite mass or with a negative or non-finite dashpot (the step divides by the mass).
  // System::add_mesh throws ConfigError with the reason.
  bool is_valid(std::string* why) const;
};

struct EnergyBreakdown {
  double kinetic_J = 0, rotational_J = 0, gravitational_J = 0, elastic_J = 0;
  double total_J() const { return kinetic_J + rotational_J + gravitational_J + elastic_J; }
};

// Also the tally each thread keeps in the force passes (summed, and maxed, over threads).
struct StepStats {
  std::size_t contacts = 0;       // particle-particle and particle-wall contacts in force
  double max_overlap_ratio = 0;   // max overlap / smaller radius
};

// Staged wall contacts of a block of particles (wall_forces.cpp): per wall, its contacts in
// ContactLanes (the four-lane kernel runs per wall, on that wall's law), and per staged particle
// and wall its entry.
struct WallContactBlock {
  static constexpr std::uint32_t kNoEntry = 0xffffffffu;
  std::vector<ContactLanes> lanes;    // per wall
  std::vector<const PairLaw*> law;    // per wall: the law of its first entry (others go scalar)
  std::vector<std::uint8_t> computed;  // per wall: its entries went through the four-lane kernel
  std::vector<std::size_t> particle;  // staged particles, in order
  std::vector<std::uint32_t> entry;   // per staged particle and wall
};

class System {
 public:
  System(MaterialTable materials, SystemSettings settings);

  Particles& particles() { return particles_; }
  const Particles& particles() const { return particles_; }
  const MaterialTable& materials() const { return materials_; }
  const SystemSettings& settings() const { return settings_; }

  int add_plane(const PlaneWall& w);
  int add_cylinder(const CylinderWall& w);
  int add_mesh(MeshWall w);
  const std::vector<PlaneWall>& planes() const { return planes_; }
  const std::vector<CylinderWall>& cylinders() const { return cylinders_; }
  PlaneWall& plane(int i) { return planes_[i]; }
  CylinderWall& cylinder(int i) { return cylinders_[i]; }
  MeshWall& mesh(int i) { return *meshes_[i]; }
  const MeshWall& mesh(int i) const { return *meshes_[i]; }
  // Total force of the particles on a plane at the last step (measure_force must be set).
  Vec3 plane_force_N(int i) const { return plane_force_[i]; }

  // Checks that every pair of materials that can meet has a law (ConfigError naming pairs.a-b).
  void validate_pairs() const;

  void step();
  // Advances n steps, calling `each` (if set) after every step with the step count.
  void run(long steps, const std::function<void(long)>& each = {});

  // Removes the particles for which `remove` is true (by index at call time); returns how many.
  std::size_t remove_particles_if(const std::function<bool(std::size_t)>& remove);

  double time_s() const { return time_s_; }
  long step_count() const { return steps_; }
  const StepStats& stats() const { return stats_; }
  std::size_t neighbor_builds() const { return neighbors_.builds(); }
  std::size_t longest_pair_row() const;  // the most listed pairs of one particle (its half-list row)
  EnergyBreakdown energy() const;
  // Bytes held per particle in the state, lists and histories (for the benchmark).
  double bytes_per_particle() const;

 private:
  void rebuild_lists(const std::vector<char>* remove);
  void rebuild_mesh_candidates(double reach_extra_m);  // mesh_contact_slots.cpp

  // The force passes, in this order (compute_forces). Pass 1 is its own parallel loop over the
  // pair list (pair_forces.cpp). Pass 2 runs in one parallel region: each step below is an
  // orphaned `omp for schedule(static) nowait` over particles, and the same static schedule over
  // the same count gives each thread the same particles in every step, so a particle's force is
  // summed in one fixed order (reactions, planes, cylinders, meshes, gravity) whatever the
  // thread count. The tally counts contacts and the deepest overlap of the calling thread.
  void compute_forces();
  void add_pair_forces(StepStats& tally);       // pair_forces.cpp: pass 1
  // Pass 1's steps (pair_forces.cpp): a thread's rows are staged in blocks (PairBlock), computed
  // four contacts at a time, and added in pair order; other pairs through the scalar law.
  struct PairBlock {
    ContactLanes lanes;
    std::uint32_t pair[ContactLanes::kCapacity];  // pair index of each entry
    std::vector<std::size_t> row_end;  // entries end of each staged row
    std::size_t first_row = 0;         // the block's first row; the others follow it
    const PairLaw* law = nullptr;      // of the first entry
    bool one_law = true;               // every entry has that law (else the block goes scalar)
  };
  void stage_pair_row(std::size_t i, PairBlock& b);
  void finish_pair_block(PairBlock& b, int thread, std::size_t& contacts, double& max_ratio);
  bool pair_contact_scalar(std::size_t i, std::uint32_t k, int thread, Vec3& f_i, Vec3& t_i, double& max_ratio);
  void pair_row_scalar(std::size_t i, int thread, std::size_t& contacts, double& max_ratio);
  std::size_t first_pair_row(int t, int nt) const;
  void gather_pair_reactions();                 // pair_forces.cpp
  void add_plane_forces(StepStats& tally);      // wall_forces.cpp
  template <class Wall, class WallVelocity>
  void wall_pass(const std::vector<Wall>& walls, const std::vector<std::uint32_t>& candidates, WallVelocity&& velocity_of,
                 std::vector<ParticleWallHistories>& histories, std::vector<std::vector<Vec3>>* measured, StepStats& tally);
  // The walls each particle may touch (wall_forces.cpp): screened again when the particles were
  // re-listed, or a wall moved more than half a skin or changed shape since it was screened.
  void screen_walls_if_needed();
  void add_cylinder_forces(StepStats& tally);   // wall_forces.cpp
  void add_mesh_forces(StepStats& tally);       // mesh_contact_slots.cpp
  void add_gravity();
  // Serial, ordered reductions after pass 2 (deterministic).
  void sum_plane_forces();                      // wall_forces.cpp
  void apply_wall_contact_events();             // wall_forces.cpp: contacts begun / ended in pass 2
  void sum_mesh_contacts();                     // mesh_contact_slots.cpp: mesh force, wear records

  // Safety (safety_checks.cpp).
  void check_overlaps(double max_overlap_ratio) const;
  void check_state() const;
  [[noreturn]] void blow_up(std::size_t i, const std::string& what) const;

  MaterialTable materials_;
  SystemSettings settings_;
  Particles particles_;
  NeighborList neighbors_;
  std::vector<PlaneWall> planes_;
  std::vector<CylinderWall> cylinders_;
  std::vector<std::unique_ptr<MeshWall>> meshes_;
  std::vector<MeshSearchGrid> mesh_grids_;

  // Per pair in contact, by its history slot (PairList::contact): the reaction (force and torque on
  // the second particle), read in pass 2. Contacts that begin or end in pass 1 are recorded per
  // thread and applied after it (contact_pool.hpp), with the reactions of the begun ones.
  // One element more than the history pool: the last is all -0.0 ("no reaction"), which the gather
  // adds for a listed pair that is not in contact, so that it needs no branch.
  struct Reaction {
    Vec3 force_N, torque_N_m;
  };
  std::vector<Reaction> pair_reaction_;
  void size_pair_reactions();  // to the history pool's capacity + 1, "no reaction" last
  std::vector<ContactEvents<ContactHistory>> pair_events_;
  std::vector<std::vector<Reaction>> pair_began_reaction_;
  std::vector<PairBlock> pair_blocks_;  // per thread
  std::vector<WallContactBlock> wall_blocks_;  // per thread
  // Per wall: the histories of its contacts with particles (planes, cylinders; contact_pool.hpp),
  // and per particle and measuring plane its force.
  std::vector<ParticleWallHistories> plane_history_, cylinder_history_;
  std::vector<std::vector<Vec3>> plane_particle_force_;
  std::vector<Vec3> plane_force_;
  // Mesh walls: candidate triangles per particle (CSR) and per-feature histories (fixed slots).
  std::vector<MeshLists> mesh_lists_;

  // Per particle, bit w set when it may touch plane (cylinder) w before the walls are screened again;
  // the walls as they were screened. (Kinds with more than 32 walls are not culled.)
  std::vector<std::uint32_t> plane_candidates_, cylinder_candidates_;
  std::vector<PlaneWall> planes_at_screen_;
  std::vector<CylinderWall> cylinders_at_screen_;
  bool walls_screened_ = false;

  std::vector<Vec3> position_at_build_;
  double range_m_ = 0;  // largest adhesive contact range among the pair laws
  double time_s_ = 0;
  long steps_ = 0;
  bool forces_valid_ = false;
  bool needs_rebuild_ = true;
  StepStats stats_;
};

}  // namespace regocal
