#include "engine/neighbor/neighbor_list.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <omp.h>

namespace regocal {

namespace {

bool dropped(const std::vector<char>* remove, std::size_t i) { return remove && (*remove)[i]; }

// Linked cells over the bounding box of the kept particles, at least the largest interaction wide.
struct CellGrid {
  Vec3 lo;
  double cell_m = 1.0;
  std::int64_t nx = 1, ny = 1, nz = 1;
  std::size_t kept = 0;  // particles not dropped

  std::size_t cells() const { return static_cast<std::size_t>(nx * ny * nz); }
  // Cell coordinates of a point (clamped at the top faces of the box).
  std::array<std::int64_t, 3> coords(const Vec3& x) const {
    return {std::min<std::int64_t>(static_cast<std::int64_t>((x.x - lo.x) / cell_m), nx - 1),
            std::min<std::int64_t>(static_cast<std::int64_t>((x.y - lo.y) / cell_m), ny - 1),
            std::min<std::int64_t>(static_cast<std::int64_t>((x.z - lo.z) / cell_m), nz - 1)};
  }
  std::size_t index(std::int64_t cx, std::int64_t cy, std::int64_t cz) const {
    return static_cast<std::size_t>((cz * ny + cy) * nx + cx);
  }
  std::size_t index_of(const Vec3& x) const {
    const auto c = coords(x);
    return index(c[0], c[1], c[2]);
  }
};

// Step 1: the grid, with cells of 2 r_max + cutoff_extra, grown until it has at most 8N + 64 cells
// (a few far-flung particles must not make it huge).
CellGrid make_cell_grid(const Particles& p, const std::vector<char>* remove, double cutoff_extra_m) {
  CellGrid g;
  Vec3 lo{std::numeric_limits<double>::max(), std::numeric_limits<double>::max(), std::numeric_limits<double>::max()};
  Vec3 hi = -lo;
  double r_max = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (dropped(remove, i)) continue;
    const Vec3& x = p.position_m[i];
    lo = {std::min(lo.x, x.x), std::min(lo.y, x.y), std::min(lo.z, x.z)};
    hi = {std::max(hi.x, x.x), std::max(hi.y, x.y), std::max(hi.z, x.z)};
    r_max = std::max(r_max, p.radius_m[i]);
    ++g.kept;
  }
  double cell = 2.0 * r_max + cutoff_extra_m;
  if (g.kept == 0) cell = 1.0, lo = hi = Vec3{};
  auto dims = [&](double c) {
    return std::array<std::int64_t, 3>{static_cast<std::int64_t>((hi.x - lo.x) / c) + 1,
                                       static_cast<std::int64_t>((hi.y - lo.y) / c) + 1,
                                       static_cast<std::int64_t>((hi.z - lo.z) / c) + 1};
  };
  auto d = dims(cell);
  while (static_cast<double>(d[0]) * d[1] * d[2] > 8.0 * g.kept + 64) {
    cell *= 1.5;
    d = dims(cell);
  }
  g.lo = lo;
  g.cell_m = cell;
  g.nx = d[0], g.ny = d[1], g.nz = d[2];
  return g;
}

// Step 2: counting sort of the kept particles by cell. Returns the new memory order (new k = old
// order[k]) and the start of each cell in it (cells() + 1 entries).
std::vector<std::uint32_t> order_by_cell(const Particles& p, const std::vector<char>* remove, const CellGrid& g,
                                         std::vector<std::uint32_t>& cell_start) {
  const std::size_t n_old = p.size();
  cell_start.assign(g.cells() + 1, 0);
  std::vector<std::uint32_t> cell_id(n_old, 0);
  for (std::size_t i = 0; i < n_old; ++i) {
    if (dropped(remove, i)) continue;
    cell_id[i] = static_cast<std::uint32_t>(g.index_of(p.position_m[i]));
    ++cell_start[cell_id[i] + 1];
  }
  for (std::size_t c = 0; c < g.cells(); ++c) cell_start[c + 1] += cell_start[c];
  std::vector<std::uint32_t> order(g.kept);
  std::vector<std::uint32_t> fill = cell_start;
  for (std::size_t i = 0; i < n_old; ++i) {
    if (dropped(remove, i)) continue;
    order[fill[cell_id[i]]++] = static_cast<std::uint32_t>(i);
  }
  return order;
}

// Step 3: the half list (j > i within r_i + r_j + cutoff_extra), rows built in parallel over
// contiguous blocks of particles and concatenated in block order (deterministic).
void build_half_list(const Particles& p, const CellGrid& g, const std::vector<std::uint32_t>& cell_start,
                     double cutoff_extra_m, int n_threads, PairList& out) {
  const std::size_t n = p.size();
  out.row_start.assign(n + 1, 0);
  std::vector<std::vector<std::uint32_t>> block_partners(n_threads);
  std::vector<std::uint32_t> row_count(n, 0);
#pragma omp parallel num_threads(n_threads)
  {
    const int t = omp_get_thread_num();
    const int nt = omp_get_num_threads();
    const std::size_t begin = n * t / nt, end = n * (t + 1) / nt;
    auto& mine = block_partners[t];
    mine.clear();
    for (std::size_t i = begin; i < end; ++i) {
      const Vec3 xi = p.position_m[i];
      const double ri = p.radius_m[i];
      const auto [cx, cy, cz] = g.coords(xi);
      const std::size_t row_begin = mine.size();
      for (std::int64_t z = std::max<std::int64_t>(cz - 1, 0); z <= std::min(cz + 1, g.nz - 1); ++z)
        for (std::int64_t y = std::max<std::int64_t>(cy - 1, 0); y <= std::min(cy + 1, g.ny - 1); ++y)
          for (std::int64_t x = std::max<std::int64_t>(cx - 1, 0); x <= std::min(cx + 1, g.nx - 1); ++x) {
            const std::size_t c = g.index(x, y, z);
            for (std::uint32_t j = std::max<std::uint32_t>(cell_start[c], static_cast<std::uint32_t>(i + 1));
                 j < cell_start[c + 1]; ++j) {
              const double reach = ri + p.radius_m[j] + cutoff_extra_m;
              if (norm2(p.position_m[j] - xi) < reach * reach) mine.push_back(j);
            }
          }
      std::sort(mine.begin() + row_begin, mine.end());
      row_count[i] = static_cast<std::uint32_t>(mine.size() - row_begin);
    }
  }
  for (std::size_t i = 0; i < n; ++i) out.row_start[i + 1] = out.row_start[i] + row_count[i];
  out.partner.resize(out.row_start[n]);
  out.contact.assign(out.row_start[n], kNoContact);
  out.history.clear();
  for (int t = 0; t < n_threads; ++t) {
    const std::size_t begin = n * t / n_threads;
    if (begin < n) std::copy(block_partners[t].begin(), block_partners[t].end(), out.partner.begin() + out.row_start[begin]);
  }
}

// Step 4: carry contact histories over: new pair (i, j) was old pair (order[i], order[j]), stored in
// the row of the smaller old index; when the pair flipped, the history changes sign. The search runs
// in parallel; the histories are then copied in new pair order, so the pool follows the list.
void carry_histories(const PairList& old, const std::vector<std::uint32_t>& order, int n_threads, PairList& out) {
  if (old.history.in_use() == 0) return;
  const std::size_t n = out.row_start.size() - 1;
  std::vector<std::uint32_t> old_slot(out.partner.size(), kNoContact);
#pragma omp parallel for schedule(static) num_threads(n_threads)
  for (std::size_t i = 0; i < n; ++i) {
    for (std::uint32_t k = out.row_start[i]; k < out.row_start[i + 1]; ++k) {
      const std::uint32_t oi = order[i], oj = order[out.partner[k]];
      const std::uint32_t a = std::min(oi, oj), b = std::max(oi, oj);
      if (a + 1 >= old.row_start.size()) continue;
      for (std::uint32_t m = old.row_start[a]; m < old.row_start[a + 1]; ++m) {
        if (old.partner[m] != b) continue;
        old_slot[k] = old.contact[m];
        break;
      }
    }
  }
  out.history.reserve(old.history.in_use());
  for (std::size_t i = 0; i < n; ++i)
    for (std::uint32_t k = out.row_start[i]; k < out.row_start[i + 1]; ++k) {
      if (old_slot[k] == kNoContact) continue;
      ContactHistory h = old.history[old_slot[k]];
      if (order[i] > order[out.partner[k]]) {
        h.tangential_spring_m = -h.tangential_spring_m;
        h.rolling_torque_Nm = -h.rolling_torque_Nm;
      }
      out.contact[k] = out.history.acquire(h);
    }
}

// Step 5: incoming pairs per particle, in ascending pair order.
void build_incoming(PairList& out) {
  const std::size_t n = out.row_start.size() - 1;
  out.incoming_start.assign(n + 1, 0);
  for (std::uint32_t j : out.partner) ++out.incoming_start[j + 1];
  for (std::size_t i = 0; i < n; ++i) out.incoming_start[i + 1] += out.incoming_start[i];
  out.incoming_pair.resize(out.partner.size());
  std::vector<std::uint32_t> fill(out.incoming_start.begin(), out.incoming_start.end() - 1);
  for (std::uint32_t k = 0; k < out.partner.size(); ++k) out.incoming_pair[fill[out.partner[k]]++] = k;
}

}  // namespace

std::vector<std::uint32_t> NeighborList::rebuild(Particles& p, const std::vector<char>* remove, double cutoff_extra_m,
                                                 int threads) {
  const CellGrid grid = make_cell_grid(p, remove, cutoff_extra_m);
  std::vector<std::uint32_t> cell_start;
  const std::vector<std::uint32_t> order = order_by_cell(p, remove, grid, cell_start);
  p.permute(order);
  const int n_threads = std::max(1, threads);
  PairList old = std::move(pairs_);
  pairs_ = PairList{};
  build_half_list(p, grid, cell_start, cutoff_extra_m, n_threads, pairs_);
  carry_histories(old, order, n_threads, pairs_);
  build_incoming(pairs_);
  ++builds_;
  return order;
}

std::vector<std::pair<std::uint32_t, std::uint32_t>> brute_force_pairs(const Particles& p, double cutoff_extra_m) {
  std::vector<std::pair<std::uint32_t, std::uint32_t>> out;
  for (std::uint32_t i = 0; i < p.size(); ++i)
    for (std::uint32_t j = i + 1; j < p.size(); ++j) {
      const double reach = p.radius_m[i] + p.radius_m[j] + cutoff_extra_m;
      if (norm2(p.position_m[j] - p.position_m[i]) < reach * reach) out.emplace_back(i, j);
    }
  return out;
}

}  // namespace regocal
