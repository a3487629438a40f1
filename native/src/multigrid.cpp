#include "lucent/multigrid.h"

#include <omp.h>

#include <algorithm>

namespace lucent::mg {
namespace {

// Loops shorter than this run on one thread: a barrier on this project's loaded 2-core machine
// costs more than it saves (docs/model.md, "Stage times").
constexpr std::size_t kParallelMin = std::size_t(1) << 16;

bool parallel(const Level& L, int threads) { return threads > 1 && L.count() >= kParallelMin; }

}  // namespace

void reset(Level& L, const glm::ivec3& n) {
  L.n = n;
  L.p = n + 2;
  for (std::vector<float>* a : {&L.diag, &L.cx, &L.cy, &L.cz, &L.inv}) a->assign(L.count(), 0.f);
}

void coarsen(const Level& f, Level& c) {
  reset(c, (f.n + 1) / 2);
  const std::size_t fsx = f.stride_x(), fsy = f.stride_y(), csx = c.stride_x(), csy = c.stride_y();
  // Scatter each fine voxel into its parent (one linear pass over the fine grid, serial so the
  // float sums are always added in the same order). diag collects e first.
  for (int i = 0; i < f.n.x; ++i)
    for (int j = 0; j < f.n.y; ++j) {
      const std::size_t row = f.index(i, j, 0), crow = c.index(i / 2, j / 2, 0);
      for (int k = 0; k < f.n.z; ++k) {
        const std::size_t v = row + k, u = crow + k / 2;
        if (!(f.diag[v] > 0.f)) continue;
        const float sum_c = f.cx[v] + f.cx[v - fsx] + f.cy[v] + f.cy[v - fsy] + f.cz[v] + f.cz[v - 1];
        c.diag[u] += std::max(0.f, f.diag[v] - sum_c);
        // Fine faces that cross the coarse voxel's +x, +y, +z faces (0 where the neighbour is
        // inactive or outside the grid: the fine level stores 0 there).
        if (i & 1) c.cx[u] += 0.5f * f.cx[v];
        if (j & 1) c.cy[u] += 0.5f * f.cy[v];
        if (k & 1) c.cz[u] += 0.5f * f.cz[v];
        c.inv[u] = 1.f;  // marks the coarse voxel active until the diagonal is complete
      }
    }
  for (int I = 0; I < c.n.x; ++I)
    for (int J = 0; J < c.n.y; ++J) {
      const std::size_t row = c.index(I, J, 0);
      for (int K = 0; K < c.n.z; ++K) {
        const std::size_t u = row + K;
        if (c.inv[u] == 0.f) continue;
        c.diag[u] += c.cx[u] + c.cx[u - csx] + c.cy[u] + c.cy[u - csy] + c.cz[u] + c.cz[u - 1];
        c.inv[u] = 0.f;
      }
    }
  finalize(c);
}

void finalize(Level& L) {
  L.inv.resize(L.count());
  for (std::size_t v = 0; v < L.count(); ++v) L.inv[v] = L.diag[v] > 0.f ? 1.f / L.diag[v] : 0.f;
  L.lo.assign(std::size_t(L.n.x) * L.n.y, 0);
  L.hi.assign(std::size_t(L.n.x) * L.n.y, 0);
  for (int i = 0; i < L.n.x; ++i)
    for (int j = 0; j < L.n.y; ++j) {
      const std::size_t row = L.index(i, j, 0), r = std::size_t(i) * L.n.y + j;
      int lo = L.n.z, hi = 0;
      for (int k = 0; k < L.n.z; ++k)
        if (L.diag[row + k] > 0.f) lo = std::min(lo, k), hi = k + 1;
      if (hi > 0) L.lo[r] = lo, L.hi[r] = hi;
    }
}

void build_hierarchy(std::vector<Level>& levels, int min_dim, int max_levels) {
  finalize(levels[0]);
  std::size_t used = 1;
  while (int(used) < max_levels) {
    const glm::ivec3 n = levels[used - 1].n;
    if (n.x <= min_dim || n.y <= min_dim || n.z <= min_dim) break;
    if (levels.size() <= used) levels.emplace_back();
    coarsen(levels[used - 1], levels[used]);
    ++used;
  }
  levels.resize(used);
}

namespace {

// One colour of red-black Gauss-Seidel on the x-slab i. Within one colour the update of a voxel
// reads only voxels of the other colour, so a row is computed densely into a buffer (contiguous:
// the compiler vectorizes it) and then only this colour's entries are stored. Inactive voxels have
// inv = 0 and stay 0. (The discarded entries read voxels of this colour that another thread may
// be writing; they are never stored, so the result is that of the strided loop.)
void gs_slab(const Level& L, const float* b, float* x, int colour, int i) {
  const std::size_t sx = L.stride_x(), sy = L.stride_y();
  const float* inv = L.inv.data();
  const float* cx = L.cx.data();
  const float* cy = L.cy.data();
  const float* cz = L.cz.data();
  constexpr int kChunk = 256;
  float tmp[kChunk];
  for (int j = 0; j < L.n.y; ++j) {
    const int k0 = (colour + i + j) & 1;
    const std::size_t row = L.index(i, j, 0);
    const int lo = L.lo[std::size_t(i) * L.n.y + j], hi = L.hi[std::size_t(i) * L.n.y + j];
    for (int c0 = lo; c0 < hi; c0 += kChunk) {
      const int len = std::min(kChunk, hi - c0);
      const std::size_t base = row + c0;
      for (int k = 0; k < len; ++k) {
        const std::size_t v = base + k;
        tmp[k] = (b[v] + cx[v] * x[v + sx] + cx[v - sx] * x[v - sx] + cy[v] * x[v + sy] + cy[v - sy] * x[v - sy] +
                  cz[v] * x[v + 1] + cz[v - 1] * x[v - 1]) *
                 inv[v];
      }
      for (int k = (k0 + c0) & 1; k < len; k += 2) x[base + k] = tmp[k];  // (c0 + k) % 2 == k0
    }
  }
}

}  // namespace

void gauss_seidel(const Level& L, const float* b, float* x, int colour, int threads) {
#pragma omp parallel for num_threads(threads) schedule(static) if (parallel(L, threads))
  for (int i = 0; i < L.n.x; ++i) gs_slab(L, b, x, colour, i);
}

void gauss_seidel_sweep(const Level& L, const float* b, float* x, int first, int threads) {
  if (parallel(L, threads)) {
    gauss_seidel(L, b, x, first, threads);
    gauss_seidel(L, b, x, 1 - first, threads);
    return;
  }
  // One pass over memory instead of two: the second colour of slab i - 1 runs right after the first
  // colour of slab i. It reads the first colour on slabs i - 2, i - 1 and i, all updated by then,
  // and slab i's first colour read the second colour of slab i - 1 before this changed it: the
  // same arithmetic in an order with the same dependencies, so the same bits as two full passes.
  for (int i = 0; i < L.n.x; ++i) {
    gs_slab(L, b, x, first, i);
    if (i > 0) gs_slab(L, b, x, 1 - first, i - 1);
  }
  if (L.n.x > 0) gs_slab(L, b, x, 1 - first, L.n.x - 1);
}

void apply(const Level& L, const float* __restrict x, float* __restrict y, int threads) {
  const std::size_t sx = L.stride_x(), sy = L.stride_y();
  // Restrict-qualified views: y aliases none of the inputs, so the row loop vectorizes.
  const float* __restrict diag = L.diag.data();
  const float* __restrict cx = L.cx.data();
  const float* __restrict cy = L.cy.data();
  const float* __restrict cz = L.cz.data();
#pragma omp parallel for num_threads(threads) schedule(static) if (parallel(L, threads))
  for (int i = 0; i < L.n.x; ++i)
    for (int j = 0; j < L.n.y; ++j) {
      const std::size_t row = L.index(i, j, 0);
      const int lo = L.lo[std::size_t(i) * L.n.y + j], hi = L.hi[std::size_t(i) * L.n.y + j];
      for (int k = lo; k < hi; ++k) {
        const std::size_t v = row + k;
        y[v] = diag[v] * x[v] - (cx[v] * x[v + sx] + cx[v - sx] * x[v - sx] + cy[v] * x[v + sy] +
                                 cy[v - sy] * x[v - sy] + cz[v] * x[v + 1] + cz[v - 1] * x[v - 1]);
      }
    }
}

void residual(const Level& L, const float* b, const float* x, float* r, int threads) {
  apply(L, x, r, threads);
#pragma omp parallel for num_threads(threads) schedule(static) if (parallel(L, threads))
  for (int i = 0; i < L.n.x; ++i)
    for (int j = 0; j < L.n.y; ++j) {
      const std::size_t row = L.index(i, j, 0);
      const int lo = L.lo[std::size_t(i) * L.n.y + j], hi = L.hi[std::size_t(i) * L.n.y + j];
      for (int k = lo; k < hi; ++k) r[row + k] = L.inv[row + k] > 0.f ? b[row + k] - r[row + k] : 0.f;
    }
}

void restrict_sum(const Level& f, const Level& c, const float* r, float* b, int threads) {
#pragma omp parallel for num_threads(threads) schedule(static) if (parallel(f, threads))
  for (int I = 0; I < c.n.x; ++I)
    for (int J = 0; J < c.n.y; ++J)
      for (int K = c.lo[std::size_t(I) * c.n.y + J]; K < c.hi[std::size_t(I) * c.n.y + J]; ++K) {
        float s = 0.f;
        for (int a = 0; a < 2; ++a)
          for (int bb = 0; bb < 2; ++bb)
            for (int d = 0; d < 2; ++d) {
              const int i = 2 * I + a, j = 2 * J + bb, k = 2 * K + d;
              if (i < f.n.x && j < f.n.y && k < f.n.z) s += r[f.index(i, j, k)];
            }
        const std::size_t u = c.index(I, J, K);
        b[u] = c.diag[u] > 0.f ? s : 0.f;
      }
}

void prolong_add(const Level& f, const Level& c, const float* xc, float* x, int threads) {
#pragma omp parallel for num_threads(threads) schedule(static) if (parallel(f, threads))
  for (int i = 0; i < f.n.x; ++i)
    for (int j = 0; j < f.n.y; ++j) {
      const std::size_t row = f.index(i, j, 0);
      const std::size_t crow = c.index(i / 2, j / 2, 0);
      const int lo = f.lo[std::size_t(i) * f.n.y + j], hi = f.hi[std::size_t(i) * f.n.y + j];
      for (int k = lo; k < hi; ++k)
        if (f.diag[row + k] > 0.f) x[row + k] += xc[crow + k / 2];
    }
}

void zero_spans(const Level& L, float* x) {
  for (int i = 0; i < L.n.x; ++i)
    for (int j = 0; j < L.n.y; ++j) {
      const std::size_t r = std::size_t(i) * L.n.y + j, row = L.index(i, j, 0);
      std::fill(x + row + L.lo[r], x + row + L.hi[r], 0.f);
    }
}

void v_cycle(const std::vector<Level>& levels, const float* r, float* z, int sweeps, int coarse_sweeps, Workspace& w,
             int threads) {
  const std::size_t nl = levels.size();
  w.x.resize(nl);
  w.b.resize(nl);
  w.r.resize(nl);
  for (std::size_t l = 0; l < nl; ++l) {  // kept between cycles and solves: no fresh pages
    const std::size_t n = levels[l].count();
    if (w.r[l].size() != n) {
      if (l > 0) w.x[l].assign(n, 0.f), w.b[l].assign(n, 0.f);
      w.r[l].assign(n, 0.f);
    }
  }
  // Down: smooth from zero, restrict the residual.
  for (std::size_t l = 0; l < nl; ++l) {
    const Level& L = levels[l];
    const float* b = l == 0 ? r : w.b[l].data();
    float* x = l == 0 ? z : w.x[l].data();
    zero_spans(L, x);
    if (l + 1 == nl) {
      // Coarsest: symmetric Gauss-Seidel, (red, black)^m then (black, red)^m.
      for (int s = 0; s < coarse_sweeps; ++s) gauss_seidel_sweep(L, b, x, 0, threads);
      for (int s = 0; s < coarse_sweeps; ++s) gauss_seidel_sweep(L, b, x, 1, threads);
      break;
    }
    for (int s = 0; s < sweeps; ++s) gauss_seidel_sweep(L, b, x, 0, threads);
    residual(L, b, x, w.r[l].data(), threads);
    restrict_sum(L, levels[l + 1], w.r[l].data(), w.b[l + 1].data(), threads);
  }
  // Up: add the coarse correction, post-smooth in the reverse colour order (the adjoint of the
  // pre-smoother, so the cycle is symmetric).
  for (std::size_t l = nl - 1; l-- > 0;) {
    const Level& L = levels[l];
    const float* b = l == 0 ? r : w.b[l].data();
    float* x = l == 0 ? z : w.x[l].data();
    prolong_add(L, levels[l + 1], w.x[l + 1].data(), x, threads);
    for (int s = 0; s < sweeps; ++s) gauss_seidel_sweep(L, b, x, 1, threads);
  }
}

double dot(const Level& L, const float* a, const float* b, int threads) {
  std::vector<double> slab(L.n.x, 0.0);
#pragma omp parallel for num_threads(threads) schedule(static) if (parallel(L, threads))
  for (int i = 0; i < L.n.x; ++i) {
    double s = 0;
    for (int j = 0; j < L.n.y; ++j) {
      const std::size_t row = L.index(i, j, 0);
      const int lo = L.lo[std::size_t(i) * L.n.y + j], hi = L.hi[std::size_t(i) * L.n.y + j];
      for (int k = lo; k < hi; ++k) s += double(a[row + k]) * b[row + k];
    }
    slab[i] = s;
  }
  double s = 0;
  for (double x : slab) s += x;
  return s;
}

}  // namespace lucent::mg
