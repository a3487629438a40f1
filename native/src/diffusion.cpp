// The diffusion model's sources, solver and exitance (diffusion.h; derivation in docs/model.md,
// "Diffusion model").
#include "lucent/diffusion.h"

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "lucent/digest.h"
#include "lucent/errors.h"
#include "lucent/fresnel.h"
#include "lucent/interrupt.h"
#include "lucent/resources.h"

namespace lucent {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr float kFltMin = 1.17549435e-38f;

double eta_at(const DiffusionMedium& m, std::size_t v) { return m.eta ? m.eta[v] : m.eta_uniform; }

// Tests on a float's bits, as 0 / 1 words: no comparison with a NaN (which raises the
// invalid-operation flag), and no branch, so a loop that ors them together vectorizes.
std::uint32_t bits_of(float x) {
  std::uint32_t b;
  std::memcpy(&b, &x, sizeof b);
  return b;
}
std::uint32_t not_finite(float x) { return std::uint32_t((bits_of(x) & 0x7F800000u) == 0x7F800000u); }
// Not (finite and >= 0): positive finite floats are the bit patterns up to FLT_MAX's, and -0 is the
// sign bit alone.
std::uint32_t not_finite_non_negative(float x) {
  const std::uint32_t b = bits_of(x);
  return std::uint32_t(b > 0x7F7FFFFFu && b != 0x80000000u);
}
// 1 <= x <= 4: for positive floats the bits order as the values do; negatives and NaNs fall outside.
bool in_ior_range(float x) { return bits_of(x) >= 0x3F800000u && bits_of(x) <= 0x40800000u; }

// sigma_t' = sigma_a + sigma_s', floored at 1e-3 / h so that D = 1 / (3 sigma_t') stays finite where
// a voxel has no medium coefficients (diffusion_coefficient, the sources' depth and the exitance).
double floored_extinction(double sigma_a, double sigma_s, double h) { return std::max(sigma_a + sigma_s, 1e-3 / h); }

// A(eta), the Robin coefficient, computed only where eta changes along a scan of the voxels: once for
// a uniform IOR (a rational function of eta, per voxel and channel it was a measurable share of the
// operator and the exitance).
class RobinByEta {
 public:
  double operator()(double eta) {
    if (!(eta == eta_)) A_ = robin_coefficient(eta_ = eta);  // NaN at first: none yet
    return A_;
  }

 private:
  double eta_ = std::numeric_limits<double>::quiet_NaN(), A_ = 0.0;
};

// Exitance per unit area and per unit fluence of a boundary face: J / phi_v = 2 D / (h + 4 A D).
double boundary_conductance(double D, double A, double h) { return 2.0 * D / (h + 4.0 * A * D); }

// |n|_1 = |n_x| + |n_y| + |n_z| of the surface normal at every voxel (spec.count() values), with
// n along the mask's gradient over the 3x3x3 neighbourhood, g = sum over the 27 neighbours of
// mask * offset (outside the grid counts as outside); 1 where g vanishes (deep inside, or a
// symmetric thin part). See the staircase note in diffusion.h. Separable: g_x(i,j,k) =
// P_x(i+1,j,k) - P_x(i-1,j,k) with P_x the 3x3 sum of the mask in the (y, z) plane, and likewise
// for y and z, so each voxel reads 18 plane sums instead of 27 neighbours three times.
std::vector<float> staircase_factors(const DiffusionMedium& m) {
  const GridSpec& s = m.spec;
  const int nx = s.dims.x, ny = s.dims.y, nz = s.dims.z;
  // On a grid padded by one voxel of zeros on every side, so the neighbours outside the grid read 0
  // with no test (the loops along z vectorize). Only interior voxels are written; the pad stays 0.
  const std::size_t sy = std::size_t(nz) + 2, sx = sy * (std::size_t(ny) + 2);
  const std::size_t padded = sx * (std::size_t(nx) + 2);
  auto at = [&](int i, int j) { return (std::size_t(i) + 1) * sx + (std::size_t(j) + 1) * sy + 1; };  // (i, j, 0)
  std::vector<std::uint8_t> mask(padded, 0), by(padded, 0), bz(padded, 0);
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j) std::copy_n(m.mask + s.index(i, j, 0), nz, mask.data() + at(i, j));
  // 1D box sums of the mask along y and z (values 0..3), then the plane sums from them.
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j) {
      const std::size_t row = at(i, j);
      for (int k = 0; k < nz; ++k) {
        const std::size_t v = row + k;
        by[v] = std::uint8_t(mask[v - sy] + mask[v] + mask[v + sy]);
        bz[v] = std::uint8_t(mask[v - 1] + mask[v] + mask[v + 1]);
      }
    }
  // P_x = box_y(box_z), P_y = box_x(box_z), P_z = box_x(box_y): 3x3 sums in the planes normal to x, y, z.
  std::vector<std::uint8_t> px(padded, 0), py(padded, 0), pz(padded, 0);
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j) {
      const std::size_t row = at(i, j);
      for (int k = 0; k < nz; ++k) {
        const std::size_t v = row + k;
        px[v] = std::uint8_t(bz[v - sy] + bz[v] + bz[v + sy]);
        py[v] = std::uint8_t(bz[v - sx] + bz[v] + bz[v + sx]);
        pz[v] = std::uint8_t(by[v - sx] + by[v] + by[v + sx]);
      }
    }
  std::vector<float> f(s.count(), 0.f);
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j) {
      const std::size_t row = at(i, j), out = s.index(i, j, 0);
      for (int k = 0; k < nz; ++k) {
        const std::size_t v = row + k;
        if (!mask[v]) continue;
        const int gx = px[v + sx] - px[v - sx], gy = py[v + sy] - py[v - sy], gz = pz[v + 1] - pz[v - 1];
        const double n2 = double(gx) * gx + double(gy) * gy + double(gz) * gz;
        f[out + k] = n2 > 0 ? float((std::abs(gx) + std::abs(gy) + std::abs(gz)) / std::sqrt(n2)) : 1.f;
      }
    }
  return f;
}

// How much of the staircase factor applies, from D / h: none below 0.4, all above 1.2, smoothstep
// between (diffusion.h, "Staircase"). Where D << h the fluence falls to nearly zero within the
// boundary voxel (close to Dirichlet), and the flux per unit of true surface follows the gradient
// inside, not the number of faces; where D >~ h it is nearly uniform across the staircase, and each
// face leaks its share, so the exitance per unit of true surface is |n|_1 J. The two ends are where
// the tilted-slab test holds in each regime (test_diffusion.cpp, TiltedSlabEmitsAsTheAlignedOne).
constexpr double kStairFrom = 0.4, kStairFull = 1.2;  // D / h
double staircase_weight(double D, double h) {
  const double t = std::clamp((D / h - kStairFrom) / (kStairFull - kStairFrom), 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

int medium_neighbours(const DiffusionMedium& m, int i, int j, int k) {
  static const int off[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  int n = 0;
  for (const auto& o : off) {
    const int a = i + o[0], b = j + o[1], c = k + o[2];
    if (m.spec.contains(a, b, c) && m.mask[m.spec.index(a, b, c)]) ++n;
  }
  return n;
}

// Calls f(begin, end) on the padded indices of every row's active span [lo, hi) of L (multigrid.h),
// slab-parallel. For elementwise work only, so the result is the same bits for any thread count.
// The solver's vectors are 0 outside the spans (zeroed on a new medium, and no kernel writes there),
// so work over the spans alone gives what work over the whole padded grid gave, in a fraction of it
// on a sparse mesh (the bunny fills 27 % of its 64^3 grid).
template <class F>
void each_span(const mg::Level& L, int threads, F&& f) {
#pragma omp parallel for num_threads(threads) schedule(static) if (threads > 1 && L.count() >= (1u << 16))
  for (int i = 0; i < L.n.x; ++i)
    for (int j = 0; j < L.n.y; ++j) {
      const std::size_t r = std::size_t(i) * L.n.y + j, row = L.index(i, j, 0);
      if (L.hi[r] > L.lo[r]) f(row + L.lo[r], row + L.hi[r]);
    }
}

// Padded multigrid vector <-> channel c of a channels-last grid field.
void pack(const mg::Level& L, const GridSpec& s, int C, int c, const float* src, double scale, float* dst) {
  std::fill(dst, dst + L.count(), 0.f);
  for (int i = 0; i < s.dims.x; ++i)
    for (int j = 0; j < s.dims.y; ++j) {
      const std::size_t r = std::size_t(i) * L.n.y + j;
      for (int k = L.lo[r]; k < L.hi[r]; ++k) {
        const std::size_t u = L.index(i, j, k);
        if (L.diag[u] > 0.f) dst[u] = static_cast<float>(src[s.index(i, j, k) * C + c] * scale);
      }
    }
}
void unpack(const mg::Level& L, const GridSpec& s, int C, int c, const float* src, float* dst) {
  for (int i = 0; i < s.dims.x; ++i)
    for (int j = 0; j < s.dims.y; ++j)
      for (int k = 0; k < s.dims.z; ++k) {
        const std::size_t u = L.index(i, j, k);
        dst[s.index(i, j, k) * C + c] = L.diag[u] > 0.f ? src[u] : 0.f;
      }
}

// r = b - A x in double on the fine level (the outer residual of solve_diffusion), over the active
// spans only (each_span): r stays 0 outside them. With no test per voxel, so the loop vectorizes:
// an inactive voxel has diag = 0, zero conductances and b = 0 (multigrid.h), so its r is +0 anyway.
void residual_double(const mg::Level& L, const double* __restrict b, const double* __restrict x, double* __restrict r,
                     int threads) {
  const std::size_t sx = L.stride_x(), sy = L.stride_y();
  const float* __restrict diag = L.diag.data();
  const float* __restrict cx = L.cx.data();
  const float* __restrict cy = L.cy.data();
  const float* __restrict cz = L.cz.data();
  each_span(L, threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t v = begin; v < end; ++v)
      r[v] = b[v] - (double(diag[v]) * x[v] -
                     (double(cx[v]) * x[v + sx] + double(cx[v - sx]) * x[v - sx] + double(cy[v]) * x[v + sy] +
                      double(cy[v - sy]) * x[v - sy] + double(cz[v]) * x[v + 1] + double(cz[v - 1]) * x[v - 1]));
  });
}

// Deterministic: per-slab partial sums added in slab order.
double dot_double(const mg::Level& L, const double* a, const double* b, int threads) {
  std::vector<double> slab(L.n.x, 0.0);
#pragma omp parallel for num_threads(threads) schedule(static) if (threads > 1 && L.count() >= (1u << 16))
  for (int i = 0; i < L.n.x; ++i) {
    double s = 0;
    for (int j = 0; j < L.n.y; ++j) {
      const std::size_t row = L.index(i, j, 0);
      const int lo = L.lo[std::size_t(i) * L.n.y + j], hi = L.hi[std::size_t(i) * L.n.y + j];
      for (int k = lo; k < hi; ++k) s += a[row + k] * b[row + k];
    }
    slab[i] = s;
  }
  double s = 0;
  for (double x : slab) s += x;
  return s;
}

// A 64-bit fingerprint of everything the operator depends on (grid, mask, coefficients, IORs): the
// first half of their XXH3-128 digest (digest.h), which runs at memory speed (a multiply-xorshift
// chain over the words took about 1.5 ms of a bunny @64 frame). Not cryptographic; a collision
// between two frames' media is vanishingly unlikely.
std::uint64_t medium_fingerprint(const DiffusionMedium& m) {
  ContentDigest d;
  const std::size_t n = m.spec.count();
  const double header[9] = {
      m.spec.origin.x,       m.spec.origin.y,       m.spec.origin.z,       m.spec.voxel_size,
      double(m.spec.dims.x), double(m.spec.dims.y), double(m.spec.dims.z), m.eta ? -1.0 : m.eta_uniform,
      double(m.channels)};
  d.update(header, sizeof(header));
  d.update(m.mask, n);
  d.update(m.sigma_a, n * m.channels * sizeof(float));
  d.update(m.sigma_s, n * m.channels * sizeof(float));
  if (m.eta) d.update(m.eta, n * sizeof(float));
  return std::stoull(d.hex().substr(0, 16), nullptr, 16);
}

}  // namespace

double robin_coefficient(double eta) {
  const double f_dr = 1.0 - diffuse_transmittance(eta);  // Egan & Hilgeman fit (fresnel.h)
  return (1.0 + f_dr) / (1.0 - f_dr);
}

double diffusion_coefficient(double sigma_a, double sigma_s, double voxel_size) {
  return 1.0 / (3.0 * floored_extinction(sigma_a, sigma_s, voxel_size));
}

void validate_diffusion_medium(const DiffusionMedium& m) {
  const glm::ivec3 d = m.spec.dims;
  if (d.x < 1 || d.y < 1 || d.z < 1) throw InvalidArgument("diffusion: grid dimensions must be >= 1");
  if (!(std::isfinite(m.spec.voxel_size) && m.spec.voxel_size > 0))
    throw InvalidArgument("diffusion: voxel_size must be finite and > 0");
  if (m.channels < 1) throw InvalidArgument("diffusion: channels must be >= 1");
  if (!m.mask || !m.sigma_a || !m.sigma_s) throw InvalidArgument("diffusion: mask, sigma_a and sigma_s are required");
  if (!m.eta && !(m.eta_uniform >= 1.0 && m.eta_uniform <= 4.0))
    throw InvalidArgument("diffusion: eta must be in [1, 4]");
  const std::size_t n = m.spec.count();
  // A branch-free pass over every coefficient first, masked or not (it vectorizes, and costs what
  // the masked scan below does at the bunny's 27 % fill and less on fuller grids). None bad means no
  // medium voxel's is; otherwise the exact scan looks at the medium voxels alone, and names the voxel.
  const std::size_t nc = n * std::size_t(m.channels);
  std::uint32_t bad = 0;
  for (std::size_t i = 0; i < nc; ++i)
    bad |= not_finite_non_negative(m.sigma_a[i]) | not_finite_non_negative(m.sigma_s[i]);
  bool ok = bad == 0;
  if (m.eta)
    for (std::size_t v = 0; v < n && ok; ++v) ok = in_ior_range(m.eta[v]) || !m.mask[v];
  if (ok) return;
  for (std::size_t v = 0; v < n; ++v) {
    if (!m.mask[v]) continue;
    if (m.eta && !in_ior_range(m.eta[v]))
      throw InvalidArgument("diffusion: eta[" + std::to_string(v) + "] is outside [1, 4]");
    for (int c = 0; c < m.channels; ++c) {
      const float a = m.sigma_a[v * m.channels + c], s = m.sigma_s[v * m.channels + c];
      if (!(std::isfinite(a) && a >= 0.f) || !(std::isfinite(s) && s >= 0.f))
        throw InvalidArgument("diffusion: sigma_a or sigma_s at voxel " + std::to_string(v) +
                              " is negative, NaN or infinite");
    }
  }
}

void diffusion_sources(const std::vector<RsmTexel>& texels, const DiffusionMedium& m, const float* triangle_eta,
                       std::size_t num_triangles, float* q) {
  validate_diffusion_medium(m);
  const GridSpec& s = m.spec;
  const int C = m.channels;
  const double h = s.voxel_size, inv_h3 = 1.0 / (h * h * h);
  auto voxel_of = [&](const glm::dvec3& p, std::size_t& v) {
    const glm::dvec3 g = glm::floor((p - s.origin) / h);
    const int i = int(std::clamp(g.x, -1.0, 1e9)), j = int(std::clamp(g.y, -1.0, 1e9)),
              k = int(std::clamp(g.z, -1.0, 1e9));
    if (!s.contains(i, j, k) || !m.mask[s.index(i, j, k)]) return false;
    v = s.index(i, j, k);
    return true;
  };
  // Adds `power` watts at p, trilinearly over the medium voxels among the eight centres around p.
  auto deposit = [&](const glm::dvec3& p, int c, double power) {
    const glm::dvec3 g = (p - s.origin) / h - 0.5;
    const glm::dvec3 base = glm::floor(g), f = g - base;
    std::size_t idx[8];
    double w[8], sum = 0;
    int used = 0;
    for (int a = 0; a < 2; ++a)
      for (int b = 0; b < 2; ++b)
        for (int d = 0; d < 2; ++d) {
          const int i = int(base.x) + a, j = int(base.y) + b, k = int(base.z) + d;
          if (!s.contains(i, j, k) || !m.mask[s.index(i, j, k)]) continue;
          const double wt = (a ? f.x : 1 - f.x) * (b ? f.y : 1 - f.y) * (d ? f.z : 1 - f.z);
          if (wt <= 0) continue;
          idx[used] = s.index(i, j, k);
          w[used++] = wt;
          sum += wt;
        }
    for (int u = 0; u < used; ++u) q[idx[u] * C + c] += static_cast<float>(power * w[u] / sum * inv_h3);
  };
  for (const RsmTexel& t : texels) {
    const glm::dvec3 p(t.position), nrm(t.normal);
    std::size_t v0 = 0;
    bool found = voxel_of(p, v0);
    for (int step = 1; step <= 4 && !found; ++step) found = voxel_of(p - nrm * (0.5 * h * step), v0);
    if (!found) continue;
    const double eta = triangle_eta && t.triangle >= 0 && std::size_t(t.triangle) < num_triangles
                           ? double(triangle_eta[t.triangle])
                           : eta_at(m, v0);
    const double ft = fresnel_transmittance(eta, t.cos_theta);
    if (!(ft > 0)) continue;
    for (int c = 0; c < C; ++c) {
      const double flux =
          C == 1 ? 0.2126 * t.flux.x + 0.7152 * t.flux.y + 0.0722 * t.flux.z : double(t.flux[std::min(c, 2)]);
      if (!(flux > 0)) continue;
      const double st = floored_extinction(m.sigma_a[v0 * C + c], m.sigma_s[v0 * C + c], h);
      double depth = (m.entry_depth ? double(m.entry_depth[v0]) : m.entry_depth_uniform) / st;
      glm::dvec3 at = s.centre(0, 0, 0);
      bool placed = false;
      std::size_t v = 0;
      for (int halvings = 0; halvings < 4 && !placed; ++halvings, depth *= 0.5) {
        at = p - nrm * depth;
        placed = voxel_of(at, v);
      }
      if (!placed) {  // the texel's own medium voxel (its centre)
        const std::size_t k = v0 % s.dims.z, j = (v0 / s.dims.z) % s.dims.y,
                          i = v0 / (std::size_t(s.dims.z) * s.dims.y);
        at = s.centre(int(i), int(j), int(k));
      }
      deposit(at, c, ft * flux);
    }
  }
}

void diffusion_operator(const DiffusionMedium& m, int channel, mg::Level& L) {
  const GridSpec& s = m.spec;
  const int C = m.channels;
  const double h = s.voxel_size;
  mg::reset(L, s.dims);
  const std::size_t sx = L.stride_x(), sy = L.stride_y();
  // Each medium voxel's D, computed once (a division) into L.inv, which finalize overwrites with
  // 1 / diag afterwards: the faces then read their neighbours' D instead of dividing again (four D
  // and three harmonic means a voxel cost a tenth of a deforming mesh's frame). D > 0 on the
  // medium, and inv is 0 elsewhere (reset, and the padding): Dn > 0 is "the neighbour is medium".
  float* Dv = L.inv.data();
  for (int i = 0; i < s.dims.x; ++i)
    for (int j = 0; j < s.dims.y; ++j) {
      const std::size_t row = s.index(i, j, 0), urow = L.index(i, j, 0);
      for (int k = 0; k < s.dims.z; ++k)
        if (m.mask[row + k])
          Dv[urow + k] = static_cast<float>(
              diffusion_coefficient(m.sigma_a[(row + k) * C + channel], m.sigma_s[(row + k) * C + channel], h));
    }
  RobinByEta robin;
  for (int i = 0; i < s.dims.x; ++i)
    for (int j = 0; j < s.dims.y; ++j)
      for (int k = 0; k < s.dims.z; ++k) {
        const std::size_t v = s.index(i, j, k);
        if (!m.mask[v]) continue;
        const std::size_t u = L.index(i, j, k);
        const double D = Dv[u];
        int inside = 0;
        // Harmonic mean on faces toward +x, +y, +z medium neighbours (flux continuity at interfaces).
        auto face = [&](std::size_t n) -> float {
          const double Dn = Dv[n];
          if (!(Dn > 0)) return 0.f;
          ++inside;
          return static_cast<float>(2.0 * D * Dn / (D + Dn));
        };
        L.cx[u] = face(u + sx);
        L.cy[u] = face(u + sy);
        L.cz[u] = face(u + 1);
        inside += (Dv[u - sx] > 0) + (Dv[u - sy] > 0) + (Dv[u - 1] > 0);
        const double e = double(m.sigma_a[v * C + channel]) * h * h +
                         (6 - inside) * h * boundary_conductance(D, robin(eta_at(m, v)), h);
        L.diag[u] = static_cast<float>(e);
      }
  for (int i = 0; i < s.dims.x; ++i)
    for (int j = 0; j < s.dims.y; ++j)
      for (int k = 0; k < s.dims.z; ++k) {
        const std::size_t u = L.index(i, j, k);
        if (L.diag[u] > 0.f) L.diag[u] += L.cx[u] + L.cx[u - sx] + L.cy[u] + L.cy[u - sy] + L.cz[u] + L.cz[u - 1];
      }
}

DiffusionStats solve_diffusion(const DiffusionMedium& m, const float* q, float* phi, bool warm_start,
                               const DiffusionParams& params, Interrupter* interrupter) {
  DiffusionSolver solver;
  return solver.solve(m, q, phi, warm_start, params, interrupter);
}

DiffusionStats DiffusionSolver::solve(const DiffusionMedium& m, const float* q, float* phi, bool warm_start,
                                      const DiffusionParams& params, Interrupter* interrupter) {
  validate_diffusion_medium(m);
  if (!q || !phi) throw InvalidArgument("diffusion: q and phi are required");
  if (!(params.tolerance > 0) || params.max_iterations < 0 || params.sweeps < 1 || params.coarse_sweeps < 1 ||
      params.threads < 0)
    throw InvalidArgument("diffusion: bad solver parameters");
  const GridSpec& s = m.spec;
  const int C = m.channels;
  const std::size_t n = s.count();
  // One branch-free pass (it vectorizes); the element is looked for only when one is bad.
  auto all_finite = [n, C](const float* a) {
    std::uint32_t bad = 0;
    for (std::size_t i = 0; i < n * C; ++i) bad |= not_finite(a[i]);
    return bad == 0;
  };
  auto refuse = [n, C](const float* a, const char* what) {
    for (std::size_t i = 0; i < n * C; ++i)
      if (!std::isfinite(a[i]))
        throw InvalidArgument("diffusion: " + std::string(what) + "[" + std::to_string(i) + "] is NaN or infinite");
  };
  if (!all_finite(q)) refuse(q, "q");
  if (warm_start && !all_finite(phi)) refuse(phi, "warm-start phi");
  // More threads than the hardware has only oversubscribe it (and each would keep a channel's scratch).
  const int threads = params.threads > 0 ? clamp_threads(params.threads) : omp_get_max_threads();
  const std::uint64_t fp = medium_fingerprint(m);
  const bool same_medium = has_medium_ && fp == fingerprint_ && int(levels_.size()) == C;
  has_medium_ = false;  // until the levels below are complete (an exception may leave them half built)
  levels_.resize(C);
  // Channels are independent problems. With several threads and channels they are solved side by
  // side, one thread each, with no barrier between them; the channels left over from an even split
  // (one of three on two threads) are solved first, one at a time, with each kernel split over every
  // thread (two barriers per red-black sweep). On this project's 2-core VM, three channels of the
  // bunny at 64^3, against splitting every channel's kernels: the solve 1.16x faster with the light
  // moving, 1.23x on a deforming mesh (whose operator build is serial); side by side alone, with one
  // thread idle for the third channel, was no faster. Every channel's arithmetic is the same either
  // way, so the result does not depend on the thread count.
  const int across = std::max(1, std::min(threads, C));
  const int lead = across > 1 ? C % across : C;  // solved one at a time with every thread
  if (int(scratch_.size()) < across) scratch_.resize(across);
  // The kernels write only inside the active spans (multigrid.h), the same for every channel, so a
  // new medium starts from zeroed vectors.
  if (!same_medium)
    for (ChannelScratch& sc : scratch_) sc.zero();
  std::vector<DiffusionStats> per(C);
  RegionGuard guard(interrupter);
  std::atomic<int> channels_done{0};
  // stop(it) for a channel on thread t: the interrupter is polled from the calling thread only
  // (thread 0 of the team, or the caller itself); the others see its stop between iterations.
  auto solve_one = [&](int c, int t, int within) {
    guard.run([&] {
      auto stop = [&](int it) {
        if (t == 0)
          guard.poll((channels_done.load() + std::min(1.0, it / double(std::max(1, params.max_iterations)))) / C);
        return guard.stopped();
      };
      per[c] = solve_channel(m, c, q, phi, warm_start, params, same_medium, scratch_[t], within, stop);
      ++channels_done;
    });
  };
  for (int c = 0; c < lead; ++c) solve_one(c, 0, threads);
#pragma omp parallel for num_threads(across) schedule(dynamic, 1) if (across > 1)
  for (int c = lead; c < C; ++c) solve_one(c, omp_get_thread_num(), 1);
  guard.rethrow();
  DiffusionStats stats;
  for (const DiffusionStats& st : per) {
    stats.iterations = std::max(stats.iterations, st.iterations);
    stats.residual = std::max(stats.residual, st.residual);
    stats.converged = stats.converged && st.converged;
  }
  has_medium_ = true;
  fingerprint_ = fp;
  return stats;
}

template <class Stop>
DiffusionStats DiffusionSolver::solve_channel(const DiffusionMedium& m, int c, const float* q, float* phi,
                                              bool warm_start, const DiffusionParams& params, bool same_medium,
                                              ChannelScratch& sc, int threads, Stop&& stop) {
  const GridSpec& s = m.spec;
  const int C = m.channels;
  const double h2 = s.voxel_size * s.voxel_size;
  // The operator depends on the medium only: a frame whose medium is the previous frame's (the
  // light moved) reuses the hierarchy.
  if (!same_medium) {
    if (levels_[c].empty()) levels_[c].emplace_back();
    diffusion_operator(m, c, levels_[c][0]);
    mg::build_hierarchy(levels_[c]);
  }
  const std::vector<mg::Level>& levels = levels_[c];
  const mg::Level& L = levels[0];
  const std::size_t N = L.count();
  // Scratch kept between solves (same grid size: no fresh pages), zeroed by solve() on a new medium.
  for (std::vector<float>* a : {&sc.bq, &sc.xf, &sc.r, &sc.e, &sc.z, &sc.p, &sc.Ap}) a->resize(N);
  for (std::vector<double>* a : {&sc.x, &sc.b, &sc.rd}) a->resize(N);
  std::vector<float>&bq = sc.bq, &xf = sc.xf, &r = sc.r, &e = sc.e, &z = sc.z, &p = sc.p, &Ap = sc.Ap;
  std::vector<double>&x = sc.x, &b = sc.b, &rd = sc.rd;
  mg::Workspace& work = sc.work;
  pack(L, s, C, c, q, h2, bq.data());
  if (warm_start)
    pack(L, s, C, c, phi, 1.0, xf.data());
  else
    std::fill(xf.begin(), xf.end(), 0.f);
  std::copy(xf.begin(), xf.end(), x.begin());
  std::copy(bq.begin(), bq.end(), b.begin());
  const double bnorm = std::sqrt(dot_double(L, b.data(), b.data(), threads));
  // The true residual b - A x in double, and its float copy for the inner solve.
  auto true_residual = [&] {
    residual_double(L, b.data(), x.data(), rd.data(), threads);
    each_span(L, threads, [&](std::size_t begin, std::size_t end) {
      for (std::size_t v = begin; v < end; ++v) r[v] = static_cast<float>(rd[v]);
    });
    return std::sqrt(dot_double(L, rd.data(), rd.data(), threads));
  };
  auto finish = [&] {
    each_span(L, threads, [&](std::size_t begin, std::size_t end) {
      for (std::size_t v = begin; v < end; ++v) xf[v] = static_cast<float>(x[v]);
    });
    unpack(L, s, C, c, xf.data(), phi);
  };
  DiffusionStats stats;
  int it = 0;
  double rnorm = bnorm > 0 ? true_residual() : 0.0;
  bool done = rnorm <= params.tolerance * bnorm;
  // Mixed-precision iterative refinement: the residual and the iterate are double (a float
  // iterate cannot reach a relative residual much below eps * cond(A)); each correction A e = r is
  // solved in float by CG (Hestenes & Stiefel) preconditioned by one symmetric V-cycle, to a
  // relative residual of kInner (or by one V-cycle when krylov is off). A stop (cancel, or another
  // channel's error) leaves phi with the iterate so far.
  constexpr double kInner = 1e-3;
  while (!done && it < params.max_iterations) {
    if (!params.krylov) {
      if (stop(it)) {
        finish();
        return stats;
      }
      ++it;
      mg::v_cycle(levels, r.data(), e.data(), params.sweeps, params.coarse_sweeps, work, threads);
    } else {
      mg::zero_spans(L, e.data());
      const double r0 = mg::dot(L, r.data(), r.data(), threads);
      mg::v_cycle(levels, r.data(), z.data(), params.sweeps, params.coarse_sweeps, work, threads);
      p = z;
      double rz = mg::dot(L, r.data(), z.data(), threads);
      while (it < params.max_iterations) {
        if (stop(it)) {
          finish();
          return stats;
        }
        ++it;
        mg::apply(L, p.data(), Ap.data(), threads);
        const double pAp = mg::dot(L, p.data(), Ap.data(), threads);
        if (!(pAp > 0) || !(rz > 0)) break;  // breakdown (round-off at convergence): refine
        const float alpha = static_cast<float>(rz / pAp);
        each_span(L, threads, [&](std::size_t begin, std::size_t end) {
          for (std::size_t v = begin; v < end; ++v) {
            e[v] += alpha * p[v];
            r[v] -= alpha * Ap[v];
          }
        });
        const double rr = mg::dot(L, r.data(), r.data(), threads);
        if (rr <= kInner * kInner * r0 || std::sqrt(rr) <= params.tolerance * bnorm) break;
        mg::v_cycle(levels, r.data(), z.data(), params.sweeps, params.coarse_sweeps, work, threads);
        const double rz_new = mg::dot(L, r.data(), z.data(), threads);
        const float beta = static_cast<float>(rz_new / rz);
        rz = rz_new;
        each_span(L, threads, [&](std::size_t begin, std::size_t end) {
          for (std::size_t v = begin; v < end; ++v) p[v] = z[v] + beta * p[v];
        });
      }
    }
    each_span(L, threads, [&](std::size_t begin, std::size_t end) {
      for (std::size_t v = begin; v < end; ++v) x[v] += e[v];
    });
    rnorm = true_residual();
    done = rnorm <= params.tolerance * bnorm;
  }
  finish();
  stats.iterations = it;
  stats.residual = bnorm > 0 ? rnorm / bnorm : 0.0;
  stats.converged = done;
  return stats;
}

void diffusion_radiance(const DiffusionMedium& m, const float* phi, float* radiance) {
  validate_diffusion_medium(m);
  const GridSpec& s = m.spec;
  const int C = m.channels;
  const double h = s.voxel_size;
  // The staircase factors cost a pass over the grid; skip them where no voxel takes any of them (the
  // subsurface media of a typical bake, D << h).
  // staircase_weight(D, h) > 0 is D / h > kStairFrom, that is sigma_t' < 1 / (3 kStairFrom h) with
  // D = 1 / (3 sigma_t') (diffusion_coefficient; its floor 1e-3 / h lies far below this).
  const float thin = static_cast<float>(1.0 / (3.0 * kStairFrom * h));
  bool any_stair = false;
  for (std::size_t v = 0; v < s.count() && !any_stair; ++v)
    if (m.mask[v])
      for (int c = 0; c < C; ++c) any_stair |= m.sigma_a[v * C + c] + m.sigma_s[v * C + c] < thin;
  const std::vector<float> stairs = any_stair ? staircase_factors(m) : std::vector<float>();
  RobinByEta robin;
  const double inv_pi = 1.0 / kPi;
  for (std::size_t v = 0; v < s.count(); ++v) {
    if (!m.mask[v]) {
      std::fill(radiance + v * C, radiance + (v + 1) * C, 0.f);
      continue;
    }
    const double A = robin(eta_at(m, v));
    for (int c = 0; c < C; ++c) {
      // boundary_conductance 2 D / (h + 4 A D) with D = 1 / (3 sigma_t'), as 2 / (3 sigma_t' h + 4 A):
      // one division per voxel and channel instead of three (this loop was a sixth of a bake).
      const double st = floored_extinction(m.sigma_a[v * C + c], m.sigma_s[v * C + c], h);
      double g = 2.0 / (3.0 * st * h + 4.0 * A);
      if (any_stair) g *= 1.0 + staircase_weight(1.0 / (3.0 * st), h) * (stairs[v] - 1.0);
      const double L = g * double(phi[v * C + c]) * inv_pi;
      // A slightly negative iterate (solver tolerance) or a non-finite one emits nothing.
      float out = std::isfinite(L) ? static_cast<float>(std::min(std::max(L, 0.0), 3.4e38)) : 0.f;
      radiance[v * C + c] = out < kFltMin ? 0.f : out;
    }
  }
}

DiffusionBalance diffusion_balance(const DiffusionMedium& m, const float* q, const float* phi, int channel) {
  validate_diffusion_medium(m);
  const GridSpec& s = m.spec;
  const int C = m.channels;
  const double h = s.voxel_size, h2 = h * h, h3 = h2 * h;
  DiffusionBalance b;
  for (int i = 0; i < s.dims.x; ++i)
    for (int j = 0; j < s.dims.y; ++j)
      for (int k = 0; k < s.dims.z; ++k) {
        const std::size_t v = s.index(i, j, k);
        if (!m.mask[v]) continue;
        const double sa = m.sigma_a[v * C + channel], f = phi[v * C + channel];
        b.injected += double(q[v * C + channel]) * h3;
        b.absorbed += sa * f * h3;
        const double D = diffusion_coefficient(sa, m.sigma_s[v * C + channel], h);
        b.exitant +=
            (6 - medium_neighbours(m, i, j, k)) * h2 * boundary_conductance(D, robin_coefficient(eta_at(m, v)), h) * f;
      }
  return b;
}

}  // namespace lucent
