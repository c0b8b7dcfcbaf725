#pragma once
// The particle-particle contact law on four contacts at once (docs/benchmarks.md, "Four contacts at
// once"). The pair pass (engine/system/pair_forces.cpp) stages the pairs of a block of rows that are
// in contact into structure-of-arrays (ContactLanes), this kernel computes them four at a time, and
// the pass adds the results to the particles in the order the scalar loop did.
//
// Bit for bit the scalar law. Every lane performs the same IEEE operations, in the same order, as
// contact_force() (contact_force.hpp and its sub-model headers) with the pair geometry of
// pair_forces.cpp: +, -, *, / and sqrt are correctly rounded in vector registers as in scalar ones,
// and the engine is compiled without fused multiply-adds (-ffp-contract=off, engine/CMakeLists.txt).
// So results do not change, at any thread count, and the engine version stays. Each expression
// below is written in the scalar code's association order ((a * b) * c where the scalar code says
// a * b * c); tests/engine/contact_lanes_test.cpp compares the two on random contacts, bit for bit.
// A change of a formula in a sub-model header must be made here too: that test fails until it is.
//
// What the kernel leaves to the scalar law: a lane is `regular` only when the contact existed at the
// last step (it has a history), is compressed (overlap > 0; a JKR contact in tension needs the
// separation distance, a cube root) and, with JKR, its warm-started Halley solve converged (the
// cold start needs a cube root). Other lanes are computed again, one by one, by contact_force():
// contacts that begin or end, a few per step. Laws with the viscous part of EPSD rolling
// (uses_rolling_inertia) are not taken here at all.
#include <cstddef>
#include <cstdint>

#include "engine/contact/contact_force.hpp"

namespace regocal {

// The contacts of a block of rows, one entry per listed pair that passed the pair pass's distance
// screen, as arrays of their components (the kernel's inputs, then its outputs); entries past
// `count`, up to a multiple of 4, are padding the kernel computes and nobody reads.
//
// The columns are arrays of a fixed size inside the struct rather than vectors: every column is
// then at a constant offset from one base address, so staging an entry (~40 stores) and the kernel's
// loads address each column as base + offset + 8 e. With one pointer per column the staging loop
// ran out of registers and reloaded a column's pointer from the stack before every store.
struct alignas(64) ContactLanes {
  static constexpr std::size_t kCapacity = 128;  // entries (a multiple of 4)
  static_assert(kCapacity % 4 == 0, "has_room leaves room for the padding only at a multiple of 4");
  using Column = double[kCapacity];
  std::size_t count = 0;
  // Inputs of a pair: separation x_i - x_j and its square, radii, inverse masses, velocities, spins.
  // Of a wall contact: its normal and overlap; r_i, inv_m_i, v_i, w_i of the particle, the wall's
  // velocity at the contact in vj, and r_j = r_i (the overlap ratio's smaller radius).
  Column dx, dy, dz, dist2, r_i, r_j, inv_m_i, inv_m_j;
  Column vix, viy, viz, vjx, vjy, vjz, wix, wiy, wiz, wjx, wjy, wjz;
  Column nx, ny, nz, overlap;
  // The contact history (read and written): tangential spring, rolling torque, JKR radius, and
  // has_history (1 when the pair has a history slot: only those lanes can be regular).
  Column sx, sy, sz, mx, my, mz, jkr_a, sliding, has_history;
  // Outputs: force on i, torque on i (rolling torque - a_i n x F_t), reaction torque on j
  // (-M - a_j n x F_t), overlap / smaller radius, and whether the lane was computed here.
  Column fx, fy, fz, tix, tiy, tiz, tjx, tjy, tjz, overlap_ratio;
  std::uint8_t regular[kCapacity];

  // Whether n more entries fit (with the padding to a multiple of 4).
  bool has_room(std::size_t n) const { return count + n <= kCapacity; }
  // Entry e's history columns from the contact's history (the empty one when it has none), and
  // back: what the pair and wall passes stage and, for a regular lane, store.
  void stage_history(std::size_t e, const ContactHistory& h, bool has_history);
  void store_history(std::size_t e, ContactHistory& h) const;
  // Fills the entries from count up to a multiple of 4 with copies of the last one (finite inputs
  // for the padding lanes); count > 0.
  void pad();
};

inline void ContactLanes::stage_history(std::size_t e, const ContactHistory& h, bool history) {
  sx[e] = h.tangential_spring_m.x, sy[e] = h.tangential_spring_m.y, sz[e] = h.tangential_spring_m.z;
  mx[e] = h.rolling_torque_Nm.x, my[e] = h.rolling_torque_Nm.y, mz[e] = h.rolling_torque_Nm.z;
  jkr_a[e] = h.touching ? h.jkr_contact_radius_m : 0.0;  // the scalar law's warm start
  sliding[e] = h.sliding ? 1.0 : 0.0;
  has_history[e] = history ? 1.0 : 0.0;
}

inline void ContactLanes::store_history(std::size_t e, ContactHistory& h) const {
  h.tangential_spring_m = {sx[e], sy[e], sz[e]};
  h.rolling_torque_Nm = {mx[e], my[e], mz[e]};
  h.jkr_contact_radius_m = jkr_a[e];
  h.touching = 1;  // a regular lane is in contact
  h.sliding = sliding[e] != 0.0 ? 1 : 0;
}

// True when contact_force_lanes can compute contacts of this law (see the file comment).
inline bool lanes_support(const PairLaw& law) { return !uses_rolling_inertia(law); }

// Computes entries [0, count) of `c` (count rounded up to 4; the padding must hold finite inputs),
// all of one pair law, with time step dt_s. Writes outputs and updated histories of the regular
// lanes; `regular` is 0 for the lanes the caller must compute with contact_force().
void contact_force_lanes(const PairLaw& law, double dt_s, ContactLanes& c);
// The same for contacts of particles with a plane or cylinder (the wall inputs above): the law of
// add_wall_contact (wall_contact.hpp), with the torque on the particle in ti (tj is not used).
void wall_contact_force_lanes(const PairLaw& law, double dt_s, ContactLanes& c);

}  // namespace regocal
