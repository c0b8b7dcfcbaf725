// Pass 1 of the force computation (docs/engine.md, "Parallel and deterministic"): every listed pair
// once, its force and torque added to the first particle, the reaction stored per contact; and the
// first step of pass 2, which gathers those reactions onto the second particles in pair order.
// Histories and reactions are kept only for pairs in contact (engine/contact/contact_pool.hpp).
//
// Each thread takes its rows (first particles) in blocks: the pairs of a block that pass the
// distance screen are staged into structure-of-arrays, the contact law runs on four of them at once
// (engine/contact/contact_lanes.hpp: bit for bit the scalar law), and the results are added to each
// row's particle in pair order, as the scalar loop did. Contacts the four-lane kernel leaves alone
// (beginning, ending, in JKR tension) and blocks of mixed or unsupported laws go through the scalar
// law, pair by pair (pair_contact_scalar).
#include <algorithm>
#include <cmath>
#include <omp.h>

#include "engine/contact/contact_lanes.hpp"
#include "engine/system/pair_contact.hpp"
#include "engine/system/system.hpp"

namespace regocal {
namespace {

// Rows are staged until a block holds this many screened pairs (then it is computed): enough to
// fill the four lanes across rows (a row has ~2-3 contacts), few enough to stay in L1.
constexpr std::size_t kBlockEntries = 64;

// The pair pass's screen: pair (i, j) is computed when within reach (reach_i = r_i + the adhesive
// range) or in contact at the last step (`slot`: a JKR contact in tension outlasts touching).
// Written with | so that the screen of a row has no branch.
[[gnu::always_inline]] inline bool passes_pair_screen(const Vec3& x_i, double reach_i, const Vec3& x_j, double r_j,
                                                      std::uint32_t slot) {
  const double touch = reach_i + r_j;
  return (norm2(x_i - x_j) < touch * touch) | (slot != kNoContact);
}

}  // namespace

// One pair through the scalar law: its force and torque added to f_i, t_i, its reaction stored (or
// recorded with a begun contact), an ended contact recorded. Returns whether it is in contact.
bool System::pair_contact_scalar(std::size_t i, std::uint32_t k, int thread, Vec3& f_i, Vec3& t_i, double& max_ratio) {
  Particles& p = particles_;
  PairList& pl = neighbors_.pairs();
  const std::uint32_t j = pl.partner[k];
  const std::uint32_t slot = pl.contact[k];
  const double r_i = p.radius_m[i], r_j = p.radius_m[j];
  const PairLaw& law = materials_.pair(p.material[i], p.material[j]);
  const ContactGeometry g = pair_contact_geometry(p, i, j, uses_rolling_inertia(law));
  const double a_i = r_i - 0.5 * std::max(g.overlap_m, 0.0), a_j = r_j - 0.5 * std::max(g.overlap_m, 0.0);
  ContactForce cf;
  ContactHistory fresh;  // a contact that begins now starts from the empty history
  ContactHistory& h = slot != kNoContact ? pl.history[slot] : fresh;
  if (!contact_force(law, g, h, settings_.time_step_s, cf)) {
    if (slot != kNoContact) pair_events_[thread].ended.push_back(k);
    return false;
  }
  max_ratio = std::max(max_ratio, g.overlap_m / std::min(r_i, r_j));
  const Vec3 n_x_ft = cross(g.normal, cf.tangential_force_N);
  f_i += cf.force_N;
  t_i += cf.rolling_torque_Nm - a_i * n_x_ft;
  const Reaction reaction{-cf.force_N, -cf.rolling_torque_Nm - a_j * n_x_ft};
  if (slot != kNoContact) {
    pair_reaction_[slot] = reaction;
  } else {
    pair_events_[thread].began.emplace_back(k, h);
    pair_began_reaction_[thread].push_back(reaction);
  }
  return true;
}

// Stages the screened pairs of row i into the thread's block (ContactLanes + the pair index of each
// entry). Idle neighbour pairs cost their distance and a slot index: no history is read for them.
// The screen has no branch (it would mispredict on about half the pairs): every pair's index is
// written at the next entry, which only a pair that passes keeps; then the kept pairs' data are
// copied into the columns. A pair whose law differs from the block's makes the whole block scalar
// (b.one_law).
void System::stage_pair_row(std::size_t i, PairBlock& b) {
  const Particles& p = particles_;
  const PairList& pl = neighbors_.pairs();
  ContactLanes& c = b.lanes;
  const std::uint32_t row_begin = pl.row_start[i], row_end = pl.row_start[i + 1];
  const std::size_t first = c.count;  // room for the whole row: add_pair_forces checked
  std::size_t count = first;
  {
    const Vec3 x_i = p.position_m[i];
    const double reach_i = p.radius_m[i] + range_m_;
    const Vec3* __restrict x = p.position_m.data();
    const double* __restrict r = p.radius_m.data();
    const std::uint32_t* __restrict partner = pl.partner.data();
    const std::uint32_t* __restrict slot = pl.contact.data();
    std::uint32_t* __restrict kept = b.pair;
    for (std::uint32_t k = row_begin; k < row_end; ++k) {
      const std::uint32_t j = partner[k];
      kept[count] = k;
      count += passes_pair_screen(x_i, reach_i, x[j], r[j], slot[k]);
    }
  }
  const Vec3 x_i = p.position_m[i], v_i = p.velocity_m_s[i], w_i = p.angular_velocity_rad_s[i];
  const double r_i = p.radius_m[i], inv_m_i = p.inv_mass_1_kg[i];
  for (std::size_t e = first; e < count; ++e) {
    const std::uint32_t k = b.pair[e], j = pl.partner[k], slot = pl.contact[k];
    const Vec3 d = x_i - p.position_m[j];
    c.dx[e] = d.x, c.dy[e] = d.y, c.dz[e] = d.z, c.dist2[e] = norm2(d);
    c.r_i[e] = r_i, c.r_j[e] = p.radius_m[j], c.inv_m_i[e] = inv_m_i, c.inv_m_j[e] = p.inv_mass_1_kg[j];
    const Vec3 v_j = p.velocity_m_s[j], w_j = p.angular_velocity_rad_s[j];
    c.vix[e] = v_i.x, c.viy[e] = v_i.y, c.viz[e] = v_i.z, c.vjx[e] = v_j.x, c.vjy[e] = v_j.y, c.vjz[e] = v_j.z;
    c.wix[e] = w_i.x, c.wiy[e] = w_i.y, c.wiz[e] = w_i.z, c.wjx[e] = w_j.x, c.wjy[e] = w_j.y, c.wjz[e] = w_j.z;
    const bool has_history = slot != kNoContact;
    c.stage_history(e, has_history ? pl.history[slot] : ContactHistory{}, has_history);
    const PairLaw* law = &materials_.pair(p.material[i], p.material[j]);
    if (b.law == nullptr) b.law = law;
    b.one_law = b.one_law && law == b.law;
  }
  c.count = count;
  b.row_end.push_back(count);
}

// Computes a staged block (rows b.first_row .. b.first_row + row_end.size()) and adds each pair to its
// row's particle in pair order: regular entries from the four-lane kernel, the rest scalar.
void System::finish_pair_block(PairBlock& b, int thread, std::size_t& contacts, double& max_ratio) {
  ContactLanes& c = b.lanes;
  PairList& pl = neighbors_.pairs();
  const std::size_t n = c.count;
  const bool vector = n > 0 && b.one_law && lanes_support(*b.law);
  if (vector) {
    c.pad();
    contact_force_lanes(*b.law, settings_.time_step_s, c);
  }
  Particles& p = particles_;
  std::size_t e = 0;
  for (std::size_t r = 0; r < b.row_end.size(); ++r) {
    const std::size_t i = b.first_row + r;
    Vec3 f_i{}, t_i{};
    for (; e < b.row_end[r]; ++e) {
      const std::uint32_t k = b.pair[e];
      if (!vector || !c.regular[e]) {
        if (pair_contact_scalar(i, k, thread, f_i, t_i, max_ratio)) ++contacts;
        continue;
      }
      ++contacts;
      max_ratio = std::max(max_ratio, c.overlap_ratio[e]);
      const Vec3 force{c.fx[e], c.fy[e], c.fz[e]};
      f_i += force;
      t_i += Vec3{c.tix[e], c.tiy[e], c.tiz[e]};
      const std::uint32_t slot = pl.contact[k];
      c.store_history(e, pl.history[slot]);
      pair_reaction_[slot] = Reaction{-force, Vec3{c.tjx[e], c.tjy[e], c.tjz[e]}};
    }
    p.force_N[i] = f_i;
    p.torque_N_m[i] = t_i;
  }
  c.count = 0;
  b.row_end.clear();
  b.law = nullptr;
  b.one_law = true;
}

// Row i pair by pair through the scalar law, the same screen first: every row without the four-lane
// kernel (SystemSettings::four_lane_contacts false, the reference its tests compare with), and with
// it a row too long for a block (a large grain among many small ones).
void System::pair_row_scalar(std::size_t i, int thread, std::size_t& contacts, double& max_ratio) {
  const Particles& p = particles_;
  const PairList& pl = neighbors_.pairs();
  const double reach_i = p.radius_m[i] + range_m_;
  Vec3 f_i{}, t_i{};
  for (std::uint32_t k = pl.row_start[i]; k < pl.row_start[i + 1]; ++k) {
    const std::uint32_t j = pl.partner[k];
    if (!passes_pair_screen(p.position_m[i], reach_i, p.position_m[j], p.radius_m[j], pl.contact[k])) continue;
    if (pair_contact_scalar(i, k, thread, f_i, t_i, max_ratio)) ++contacts;
  }
  particles_.force_N[i] = f_i;
  particles_.torque_N_m[i] = t_i;
}

std::size_t System::longest_pair_row() const {
  const PairList& pl = neighbors_.pairs();
  std::size_t longest = 0;
  for (std::size_t i = 0; i + 1 < pl.row_start.size(); ++i)
    longest = std::max<std::size_t>(longest, pl.row_start[i + 1] - pl.row_start[i]);
  return longest;
}

// The first row of thread t of nt in pass 1: the rows are split where the running count of listed
// pairs, plus kRowCostPairs per row, crosses t / nt of its total. In a settling packing the dense
// bottom rows hold several times the pairs of the loose top ones, so an even split by count left
// one thread waiting for the other. Which thread computes a row changes no bit: each row's pairs
// are added in pair order, and the contact events are applied in row order.
std::size_t System::first_pair_row(int t, int nt) const {
  constexpr std::size_t kRowCostPairs = 2;  // a row's own work (its particle, its block entry)
  const PairList& pl = neighbors_.pairs();
  const std::size_t n = particles_.size();
  const auto cost = [&](std::size_t i) { return pl.row_start[i] + kRowCostPairs * i; };
  const double target = static_cast<double>(cost(n)) * t / nt;
  std::size_t lo = 0, hi = n;  // the first row whose cost before it reaches the target
  while (lo < hi) {
    const std::size_t mid = lo + (hi - lo) / 2;
    if (static_cast<double>(cost(mid)) < target) lo = mid + 1;
    else hi = mid;
  }
  return lo;
}

void System::add_pair_forces(StepStats& tally) {
  PairList& pl = neighbors_.pairs();
  std::size_t contacts = 0;
  double max_ratio = 0;
#pragma omp parallel num_threads(settings_.threads) reduction(+ : contacts) reduction(max : max_ratio)
  {
    const int thread = omp_get_thread_num(), threads = omp_get_num_threads();
    PairBlock& b = pair_blocks_[thread];
    // Each thread takes one run of consecutive rows (so a block's rows follow from its first),
    // split by cost rather than by count (first_pair_row).
    const std::size_t end = first_pair_row(thread + 1, threads);
    for (std::size_t i = first_pair_row(thread, threads); i < end; ++i) {
      // The screen writes up to one entry per listed pair: a row that does not fit computes the
      // block first, one longer than a block goes scalar, as every row does without the kernel.
      const std::size_t listed = pl.row_start[i + 1] - pl.row_start[i];
      const bool scalar_row = !settings_.four_lane_contacts || listed > ContactLanes::kCapacity;
      if ((scalar_row || !b.lanes.has_room(listed)) && !b.row_end.empty()) finish_pair_block(b, thread, contacts, max_ratio);
      if (scalar_row) {
        pair_row_scalar(i, thread, contacts, max_ratio);
        continue;
      }
      if (b.row_end.empty()) b.first_row = i;
      stage_pair_row(i, b);
      if (b.lanes.count >= kBlockEntries) finish_pair_block(b, thread, contacts, max_ratio);
    }
    if (!b.row_end.empty()) finish_pair_block(b, thread, contacts, max_ratio);
  }
  apply_contact_events(pair_events_, pl.contact, pl.history, [&](std::size_t t, std::size_t k, std::uint32_t s) {
    if (s + 1 >= pair_reaction_.size()) size_pair_reactions();
    pair_reaction_[s] = pair_began_reaction_[t][k];
  });
  for (auto& r : pair_began_reaction_) r.clear();
  tally.contacts += contacts;
  tally.max_overlap_ratio = std::max(tally.max_overlap_ratio, max_ratio);
}

namespace {
// Adding -0.0 leaves every double as it was (x + -0.0 == x, bit for bit, -0.0 and +0.0 included;
// +0.0 would turn a -0.0 into +0.0), so the gather may add this for a pair without a contact.
constexpr double kMinusZero = -0.0;
}  // namespace

void System::size_pair_reactions() {
  const std::size_t size = neighbors_.pairs().history.capacity() + 1;
  pair_reaction_.reserve(size);  // exactly: resize alone would double the allocation
  pair_reaction_.resize(size);
  pair_reaction_.back() = Reaction{{kMinusZero, kMinusZero, kMinusZero}, {kMinusZero, kMinusZero, kMinusZero}};
}

void System::gather_pair_reactions() {
  Particles& p = particles_;
  const std::size_t n = p.size();
  const PairList& pl = neighbors_.pairs();
  const std::uint32_t none = static_cast<std::uint32_t>(pair_reaction_.size() - 1);  // "no reaction"
#pragma omp for schedule(static) nowait
  for (std::size_t i = 0; i < n; ++i) {
    Vec3 f = p.force_N[i], t = p.torque_N_m[i];
    // Branch-free: whether a listed pair is in contact is as good as random here, and a
    // mispredicted branch per listed pair cost more than the adds.
    for (std::uint32_t q = pl.incoming_start[i]; q < pl.incoming_start[i + 1]; ++q) {
      const std::uint32_t slot = pl.contact[pl.incoming_pair[q]];
      const Reaction& r = pair_reaction_[slot == kNoContact ? none : slot];
      f += r.force_N;
      t += r.torque_N_m;
    }
    p.force_N[i] = f;
    p.torque_N_m[i] = t;
  }
}

}  // namespace regocal
