#pragma once
// Linked cells + a Verlet half list with a skin. On every rebuild the particles are re-ordered by
// cell (memory order follows space, so neighbours are near in memory) and the contact history is
// carried over to the new list. Cost is linear in N; a rebuild happens when some particle has moved
// more than half the skin since the last one (System decides).
#include <cstdint>
#include <vector>

#include "engine/contact/contact_force.hpp"
#include "engine/contact/contact_pool.hpp"
#include "engine/core/cache_line_allocator.hpp"
#include "engine/particles/particles.hpp"

namespace regocal {

static_assert(sizeof(ContactHistory) == kCacheLine_bytes, "a contact history fills one cache line (PairList::history)");

// Pairs (i, j > i) within r_i + r_j + cutoff_extra, as compressed rows, and for each particle the
// pairs in which it is the second member (so forces are gathered in a fixed order, without atomics:
// results do not depend on the thread count).
struct PairList {
  std::vector<std::uint32_t> row_start;       // N + 1
  std::vector<std::uint32_t> partner;         // j of each pair
  // Per pair: its slot in `history` while in contact, else kNoContact (contact_pool.hpp).
  std::vector<std::uint32_t> contact;
  // The histories of the pairs in contact (spring defined for v_i - v_j), 64 bytes each, on cache
  // lines; after a rebuild they lie in pair order, so the pair pass reads them in sequence.
  ContactPool<ContactHistory> history;
  std::vector<std::uint32_t> incoming_start;  // N + 1
  std::vector<std::uint32_t> incoming_pair;   // pair indices, ascending
  std::size_t size() const { return partner.size(); }
};

class NeighborList {
 public:
  // Drops particles with remove[k] != 0 (may be null), re-orders the rest by cell, rebuilds the
  // list with cutoff r_i + r_j + cutoff_extra_m and carries histories over. Returns the order
  // applied: new particle k is old particle order[k] (callers re-order their per-particle data).
  std::vector<std::uint32_t> rebuild(Particles& p, const std::vector<char>* remove, double cutoff_extra_m, int threads);

  const PairList& pairs() const { return pairs_; }
  PairList& pairs() { return pairs_; }
  std::size_t builds() const { return builds_; }

 private:
  PairList pairs_;
  std::size_t builds_ = 0;
};

// All pairs within r_i + r_j + cutoff_extra by testing every pair: the reference for tests.
std::vector<std::pair<std::uint32_t, std::uint32_t>> brute_force_pairs(const Particles& p, double cutoff_extra_m);

}  // namespace regocal
