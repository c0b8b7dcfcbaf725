#pragma once
// What the force loop keeps per mesh wall and particle (engine/system/, internal to System):
// the candidate triangles found at the last list build (CSR), a fixed number of contact-history
// slots keyed by mesh feature (face, edge or vertex id), and the contacts of this step for the
// serial, ordered reduction onto the mesh (its force and, with wear, its Archard work).
// A contact keeps its tangential spring while it stays on the same feature; one that moves to a
// neighbouring feature starts afresh (as LIGGGHTS' mesh contact history does per triangle).
#include <cstdint>
#include <vector>

#include "engine/contact/contact_force.hpp"
#include "engine/contact/contact_pool.hpp"
#include "engine/core/vec3.hpp"

namespace regocal {

// History slots per particle and mesh: a sphere touches at most a few features of a smooth mesh at
// once (a face, or the edges and vertex of a corner); a seventh contact runs without history.
inline constexpr int kMeshSlots = 6;

struct MeshSlot {
  int feature = -1;  // -1: free
  ContactHistory history;
};

struct MeshParticleContact {  // per contact, for the serial reduction onto the mesh
  int triangle;
  Vec3 force_on_mesh_N;
  double shear_work_J, normal_impulse_N_s, force_sliding_J;
  double rolling_work_J;  // energy the rolling resistance dissipated this step (engine/contact/rolling_epsd.hpp)
};

struct MeshLists {
  std::vector<std::uint32_t> start;  // CSR rows of `triangles`, one per particle
  std::vector<int> triangles;
  // Per particle: the first of its kMeshSlots slots in `slots`, or kNoContact. Only particles with
  // candidate triangles have slots (the others cannot touch the mesh until the next list build),
  // packed in particle order at every build.
  std::vector<std::uint32_t> slot_block;
  std::vector<MeshSlot> slots;
  std::vector<std::vector<MeshParticleContact>> per_particle;
  Vec3 offset_at_build;
};

// The history slot of a contact on `feature_id` among one particle's kMeshSlots `slots`: the slot
// it had at the last step, else the first free slot not yet taken this step (claimed for it, with
// a fresh history), else -1 (the contact then runs without history). Marks the slot in `kept`.
inline int claim_mesh_slot(MeshSlot* slots, bool* kept, int feature_id) {
  int slot = -1;
  for (int s = 0; s < kMeshSlots; ++s)
    if (slots[s].feature == feature_id) slot = s;
  for (int s = 0; s < kMeshSlots && slot < 0; ++s)
    if (slots[s].feature < 0 && !kept[s]) slot = s, slots[s] = MeshSlot{feature_id, {}};
  if (slot >= 0) kept[slot] = true;
  return slot;
}

// Frees the slots not marked in `kept`. A free slot always holds MeshSlot{} (a claimed slot is only
// ever reset to it), so only slots in use are written, not 6 x 72 bytes of stores a step.
inline void free_unkept_slots(MeshSlot* slots, const bool* kept) {
  for (int s = 0; s < kMeshSlots; ++s)
    if (slots[s].feature >= 0 && !kept[s]) slots[s] = MeshSlot{};
}

}  // namespace regocal
