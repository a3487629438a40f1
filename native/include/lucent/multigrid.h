// A cell-centred geometric multigrid for symmetric 7-point operators on a masked voxel grid (the
// discrete diffusion equation of diffusion.h). Shared by the CPU solver (diffusion.cpp) and the GPU
// backend, which builds the same hierarchy on the host and iterates on it in GLSL.
//
// Each level stores, per voxel of a grid padded by one inactive voxel on every side (so stencils
// need no bounds checks), the diagonal and the conductances to the +x, +y and +z neighbours; an
// inactive voxel has diag = 0 and zero conductances. Row v of the operator is
//   (A x)_v = diag_v x_v - sum_n c_vn x_n,   diag_v = sum_n c_vn + e_v,
// with e_v >= 0 the voxel's absorption and boundary terms: a symmetric, weakly diagonally dominant
// M-matrix, positive definite when every connected component has some e_v > 0.
//
// Coarsening pairs voxels 2x2x2 (a coarse voxel is active when any child is). The coarse e is the
// sum of the children's e (absorption sum_child sigma_a h^3 = sigma_a (2h)^3, and the boundary faces
// of the children, whose conductances add over the coarse face's area). The coarse conductance
// across a coarse face is half the sum of the fine conductances through it: the sum (Galerkin
// aggregation, R A P with piecewise-constant P) gives 4 D h = 2 D (2h), twice the coarse-grid
// discretization D (2h), and is known to make aggregation V-cycles converge slowly (Braess 1995);
// the half makes it the rediscretized operator for constant coefficients and stays symmetric.
// Restriction sums the children (R = P^T), prolongation injects the parent (P).
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

namespace lucent::mg {

struct Level {
  glm::ivec3 n{0};                      // interior dimensions
  glm::ivec3 p{0};                      // padded dimensions n + 2
  std::vector<float> diag, cx, cy, cz;  // padded count; cx[v] couples v and v + (1,0,0)
  std::vector<float> inv;               // 1 / diag, 0 on inactive voxels (finalize)
  std::vector<int> lo, hi;              // per row (i, j): active voxels lie in k in [lo, hi) (finalize)
  std::size_t count() const { return std::size_t(p.x) * p.y * p.z; }
  // Padded index of interior voxel (i,j,k), 0 <= i < n.x.
  std::size_t index(int i, int j, int k) const { return (std::size_t(i + 1) * p.y + (j + 1)) * p.z + (k + 1); }
  std::size_t stride_x() const { return std::size_t(p.y) * p.z; }
  std::size_t stride_y() const { return std::size_t(p.z); }
};

// Makes L an empty level of interior dimensions n (all voxels inactive), reusing its storage: a
// solver that keeps its levels between frames touches no fresh pages (a page fault costs
// microseconds on this project's virtual machines, populated_allocator.h).
void reset(Level& L, const glm::ivec3& n);

// Fills inv and the row spans from diag (after the coefficients are set).
void finalize(Level& L);

// coarse = the next coarser level of fine (dimensions ceil(n / 2)), see the note at the top.
void coarsen(const Level& fine, Level& coarse);

// levels[0] holds the finest level (finalized here); levels[1..] are rebuilt from it (reusing the
// storage of any levels already there) while every dimension of the coarsest exceeds min_dim, at
// most max_levels levels in all.
void build_hierarchy(std::vector<Level>& levels, int min_dim = 3, int max_levels = 12);

// Smoothing and transfers. Vectors are padded-count floats, zero on inactive voxels; the kernels
// visit only each row's active span [lo, hi) and leave everything outside it untouched, so a
// vector must be zero there when first used with a level. `threads` is
// the OpenMP thread count (results never depend on it: red-black Gauss-Seidel updates one colour
// at a time, every other operation writes disjoint outputs).
//   colour 0 = red ((i+j+k) even), 1 = black.
void gauss_seidel(const Level& L, const float* b, float* x, int colour, int threads);
// Colour `first`, then the other: the same result as two gauss_seidel calls (one pass over memory
// when it runs on one thread).
void gauss_seidel_sweep(const Level& L, const float* b, float* x, int first, int threads);
void residual(const Level& L, const float* b, const float* x, float* r, int threads);  // r = b - A x
void apply(const Level& L, const float* x, float* y, int threads);                     // y = A x
void zero_spans(const Level& L, float* x);                                             // x = 0 on the active spans
void restrict_sum(const Level& fine, const Level& coarse, const float* r, float* b, int threads);
void prolong_add(const Level& fine, const Level& coarse, const float* xc, float* x, int threads);

// One symmetric V-cycle as a linear map z = M r (z is overwritten; zero initial guess), `sweeps`
// red-black pre-smoothing sweeps and as many black-red post-smoothing sweeps per level, and a
// symmetric Gauss-Seidel solve of `coarse_sweeps` sweeps on the coarsest. M is symmetric positive
// definite, so it can precondition CG. work holds per-level scratch (allocated on first use).
struct Workspace {
  std::vector<std::vector<float>> x, b, r;
  void zero() {
    for (auto* a : {&x, &b, &r})
      for (auto& v : *a) std::fill(v.begin(), v.end(), 0.f);
  }
};
void v_cycle(const std::vector<Level>& levels, const float* r, float* z, int sweeps, int coarse_sweeps, Workspace& work,
             int threads);

// Deterministic dot product in double: per-x-slab partial sums added in slab order, whatever the
// thread count.
double dot(const Level& L, const float* a, const float* b, int threads);

}  // namespace lucent::mg
