#pragma once
// Storage for the contact histories of the contacts that exist, instead of one history for every
// pair that might touch. A settled packing lists ~2x more neighbour pairs (within the skin) than
// are in contact, and a wall meets only the grains beside it, so a dense history per listed pair
// (or per particle and wall) held most of the engine's memory per particle (docs/benchmarks.md,
// "Memory per particle").
//
// Each owner (a listed pair, or a particle with one wall) holds a 4-byte slot index: kNoContact,
// or the slot of its history in the pool. The force passes run in parallel, so they never change
// the pool: a contact that begins this step is computed on a fresh history and recorded, with its
// history, in the thread's ContactEvents; one that ends is recorded by its owner. After the pass,
// apply_contact_events() (serial, in thread order) frees and claims the slots. Slot numbers do
// not enter any force, so results are the same as with a dense history, bit for bit.
#include <cstdint>
#include <utility>
#include <vector>

#include "engine/contact/contact_force.hpp"
#include "engine/core/cache_line_allocator.hpp"

namespace regocal {

inline constexpr std::uint32_t kNoContact = 0xffffffffu;

// Slots of `Entry` (a ContactHistory, possibly with more per-contact data), reused through a free list.
template <class Entry>
class ContactPool {
 public:
  Entry& operator[](std::uint32_t slot) { return entries_[slot]; }
  const Entry& operator[](std::uint32_t slot) const { return entries_[slot]; }
  std::uint32_t acquire(const Entry& e) {
    if (free_.empty()) {
      entries_.push_back(e);
      return static_cast<std::uint32_t>(entries_.size() - 1);
    }
    const std::uint32_t s = free_.back();
    free_.pop_back();
    entries_[s] = e;
    return s;
  }
  void release(std::uint32_t slot) { free_.push_back(slot); }
  void clear() {
    entries_.clear();
    free_.clear();
  }
  std::size_t capacity() const { return entries_.size(); }  // slots in use or free
  std::size_t in_use() const { return entries_.size() - free_.size(); }
  void reserve(std::size_t n) { entries_.reserve(n); }

 private:
  std::vector<Entry, CacheLineAllocator<Entry>> entries_;
  std::vector<std::uint32_t> free_;
};

// One thread's contacts that began or ended during a force pass, by owner (see the file comment).
template <class Entry>
struct ContactEvents {
  std::vector<std::pair<std::uint32_t, Entry>> began;
  std::vector<std::uint32_t> ended;
  void clear() {
    began.clear();
    ended.clear();
  }
};

// Applies the events of every thread, in thread order: ended contacts free their slots, begun ones
// claim a slot holding the history they were recorded with, and `on_began(thread, k, slot)` is
// called for the k-th begun contact of each thread (for data kept beside the pool). `slot_of[owner]`
// is the owner's slot. Clears the events.
template <class Entry, class OnBegan>
void apply_contact_events(std::vector<ContactEvents<Entry>>& per_thread, std::vector<std::uint32_t>& slot_of,
                          ContactPool<Entry>& pool, OnBegan&& on_began) {
  for (std::size_t t = 0; t < per_thread.size(); ++t) {
    ContactEvents<Entry>& ev = per_thread[t];
    for (std::uint32_t owner : ev.ended) {
      pool.release(slot_of[owner]);
      slot_of[owner] = kNoContact;
    }
    for (std::size_t k = 0; k < ev.began.size(); ++k) {
      const std::uint32_t slot = pool.acquire(ev.began[k].second);
      slot_of[ev.began[k].first] = slot;
      on_began(t, k, slot);
    }
    ev.clear();
  }
}
template <class Entry>
void apply_contact_events(std::vector<ContactEvents<Entry>>& per_thread, std::vector<std::uint32_t>& slot_of,
                          ContactPool<Entry>& pool) {
  apply_contact_events(per_thread, slot_of, pool, [](std::size_t, std::size_t, std::uint32_t) {});
}

// Per-owner slots after particles are re-ordered: new particle k is old particle order[k]; particles
// added since `slot` was sized (order[k] >= its size) have kNoContact.
inline std::vector<std::uint32_t> reordered_slots(const std::vector<std::uint32_t>& slot, const std::vector<std::uint32_t>& order) {
  std::vector<std::uint32_t> out(order.size(), kNoContact);
  for (std::size_t k = 0; k < order.size(); ++k)
    if (order[k] < slot.size()) out[k] = slot[order[k]];
  return out;
}

// The histories of one wall's contacts with the particles: a slot per particle, the pool and each
// thread's events. Particles are re-ordered (and dropped) at every list rebuild: reorder() follows
// them and re-packs the pool in the new particle order.
struct ParticleWallHistories {
  std::vector<std::uint32_t> slot;  // per particle
  ContactPool<ContactHistory> pool;
  std::vector<ContactEvents<ContactHistory>> events;  // per thread

  // New particle k is old particle order[k]; particles added since the last call (index >= the old
  // size) have no contact yet.
  void reorder(const std::vector<std::uint32_t>& order) {
    slot = reordered_slots(slot, order);
    ContactPool<ContactHistory> packed;
    packed.reserve(pool.in_use());
    for (std::uint32_t& s : slot)
      if (s != kNoContact) s = packed.acquire(pool[s]);
    pool = std::move(packed);
  }
  void apply_events() { apply_contact_events(events, slot, pool); }
};

}  // namespace regocal
