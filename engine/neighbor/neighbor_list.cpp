#include "engine/neighbor/neighbor_list.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <omp.h>

namespace regocal {

std::vector<std::uint32_t> NeighborList::rebuild(Particles& p, const std::vector<char>* remove, double cutoff_extra_m,
                                                 int threads) {
  const std::size_t n_old = p.size();
  // 1. Cells over the bounding box of the kept particles.
  Vec3 lo{std::numeric_limits<double>::max(), std::numeric_limits<double>::max(), std::numeric_limits<double>::max()};
  Vec3 hi = -lo;
  double r_max = 0;
  std::size_t kept = 0;
  for (std::size_t i = 0; i < n_old; ++i) {
    if (remove && (*remove)[i]) continue;
    const Vec3& x = p.position_m[i];
    lo = {std::min(lo.x, x.x), std::min(lo.y, x.y), std::min(lo.z, x.z)};
    hi = {std::max(hi.x, x.x), std::max(hi.y, x.y), std::max(hi.z, x.z)};
    r_max = std::max(r_max, p.radius_m[i]);
    ++kept;
  }
  double cell = 2.0 * r_max + cutoff_extra_m;
  if (kept == 0) cell = 1.0, lo = hi = Vec3{};
  auto dims = [&](double c) {
    return std::array<std::int64_t, 3>{static_cast<std::int64_t>((hi.x - lo.x) / c) + 1,
                                       static_cast<std::int64_t>((hi.y - lo.y) / c) + 1,
                                       static_cast<std::int64_t>((hi.z - lo.z) / c) + 1};
  };
  auto d = dims(cell);
  // A few far-flung particles must not make the grid huge: grow cells until it has <= 8N + 64.
  while (static_cast<double>(d[0]) * d[1] * d[2] > 8.0 * kept + 64) {
    cell *= 1.5;
    d = dims(cell);
  }
  const std::int64_t nx = d[0], ny = d[1], nz = d[2];
  const std::size_t n_cells = static_cast<std::size_t>(nx * ny * nz);
  auto cell_of = [&](const Vec3& x) {
    std::int64_t cx = std::min<std::int64_t>(static_cast<std::int64_t>((x.x - lo.x) / cell), nx - 1);
    std::int64_t cy = std::min<std::int64_t>(static_cast<std::int64_t>((x.y - lo.y) / cell), ny - 1);
    std::int64_t cz = std::min<std::int64_t>(static_cast<std::int64_t>((x.z - lo.z) / cell), nz - 1);
    return static_cast<std::size_t>((cz * ny + cy) * nx + cx);
  };

  // 2. Counting sort by cell: the new memory order.
  std::vector<std::uint32_t> cell_count(n_cells + 1, 0);
  std::vector<std::uint32_t> cell_id(n_old, 0);
  for (std::size_t i = 0; i < n_old; ++i) {
    if (remove && (*remove)[i]) continue;
    cell_id[i] = static_cast<std::uint32_t>(cell_of(p.position_m[i]));
    ++cell_count[cell_id[i] + 1];
  }
  for (std::size_t c = 0; c < n_cells; ++c) cell_count[c + 1] += cell_count[c];
  std::vector<std::uint32_t> cell_start = cell_count;  // start of each cell in the new order
  std::vector<std::uint32_t> order(kept);
  {
    std::vector<std::uint32_t> fill = cell_start;
    for (std::size_t i = 0; i < n_old; ++i) {
      if (remove && (*remove)[i]) continue;
      order[fill[cell_id[i]]++] = static_cast<std::uint32_t>(i);
    }
  }
  p.permute(order);
  const std::size_t n = p.size();

  // 3. Half list, rows built in parallel over contiguous blocks of particles (deterministic).
  PairList old = std::move(pairs_);
  PairList& out = pairs_;
  out = PairList{};
  out.row_start.assign(n + 1, 0);
  const int n_threads = std::max(1, threads);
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
      const std::int64_t cx = std::min<std::int64_t>(static_cast<std::int64_t>((xi.x - lo.x) / cell), nx - 1);
      const std::int64_t cy = std::min<std::int64_t>(static_cast<std::int64_t>((xi.y - lo.y) / cell), ny - 1);
      const std::int64_t cz = std::min<std::int64_t>(static_cast<std::int64_t>((xi.z - lo.z) / cell), nz - 1);
      const std::size_t row_begin = mine.size();
      for (std::int64_t z = std::max<std::int64_t>(cz - 1, 0); z <= std::min(cz + 1, nz - 1); ++z)
        for (std::int64_t y = std::max<std::int64_t>(cy - 1, 0); y <= std::min(cy + 1, ny - 1); ++y)
          for (std::int64_t x = std::max<std::int64_t>(cx - 1, 0); x <= std::min(cx + 1, nx - 1); ++x) {
            const std::size_t c = static_cast<std::size_t>((z * ny + y) * nx + x);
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
  out.history.assign(out.row_start[n], ContactHistory{});
  for (int t = 0; t < n_threads; ++t) {
    const std::size_t begin = n * t / n_threads;
    if (begin < n) std::copy(block_partners[t].begin(), block_partners[t].end(), out.partner.begin() + out.row_start[begin]);
  }

  // 4. Carry contact histories over: new pair (i, j) was old pair (order[i], order[j]), stored in
  //    the row of the smaller old index; when the pair flipped, the history changes sign.
  if (!old.partner.empty()) {
#pragma omp parallel for schedule(static) num_threads(n_threads)
    for (std::size_t i = 0; i < n; ++i) {
      for (std::uint32_t k = out.row_start[i]; k < out.row_start[i + 1]; ++k) {
        const std::uint32_t oi = order[i], oj = order[out.partner[k]];
        const std::uint32_t a = std::min(oi, oj), b = std::max(oi, oj);
        if (a + 1 >= old.row_start.size()) continue;
        for (std::uint32_t m = old.row_start[a]; m < old.row_start[a + 1]; ++m) {
          if (old.partner[m] != b) continue;
          ContactHistory h = old.history[m];
          if (oi > oj) {
            h.tangential_spring_m = -h.tangential_spring_m;
            h.rolling_torque_Nm = -h.rolling_torque_Nm;
          }
          out.history[k] = h;
          break;
        }
      }
    }
  }

  // 5. Incoming pairs per particle, in ascending pair order.
  out.incoming_start.assign(n + 1, 0);
  for (std::uint32_t j : out.partner) ++out.incoming_start[j + 1];
  for (std::size_t i = 0; i < n; ++i) out.incoming_start[i + 1] += out.incoming_start[i];
  out.incoming_pair.resize(out.partner.size());
  {
    std::vector<std::uint32_t> fill(out.incoming_start.begin(), out.incoming_start.end() - 1);
    for (std::uint32_t k = 0; k < out.partner.size(); ++k) out.incoming_pair[fill[out.partner[k]]++] = k;
  }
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
