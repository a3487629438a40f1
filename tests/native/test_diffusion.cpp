// The diffusion model (diffusion.h) against closed forms: a point source in an infinite medium, the
// reflectance and transmittance of a slab and of a two-layer slab with the Robin (extrapolated)
// boundary condition, the energy balance, and convergence as the grid is refined.
#include "lucent/diffusion.h"
#include "lucent/diffusion_media.h"
#include "lucent/diffusion_stage.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "lucent/errors.h"
#include "lucent/fresnel.h"
#include "lucent/radiance.h"
#include "lucent/voxelize.h"
#include "voxel_test_meshes.h"

namespace lucent {
namespace {

constexpr double kPi = 3.14159265358979323846;

// One grey medium of absorption sa and reduced scattering ss (1/m, g = 0) and IOR eta.
Medium grey_medium(double sa, double ss, double eta) {
  Medium med;
  med.sigma_t = {float(sa + ss), float(sa + ss), float(sa + ss)};
  med.albedo = {float(ss / (sa + ss)), float(ss / (sa + ss)), float(ss / (sa + ss))};
  med.ior = float(eta);
  return med;
}

// A grid with per-voxel coefficients owned by the test.
// Cancels at the first poll.
struct StopNow : Interrupter {
  bool poll(double) override { return true; }
};

struct Problem {
  GridSpec spec;
  int C = 1;
  std::vector<std::uint8_t> mask;
  std::vector<float> sigma_a, sigma_s, q, phi;
  double eta = 1.0;
  Problem(glm::ivec3 dims, double h, int channels = 1) : C(channels) {
    spec.dims = dims;
    spec.voxel_size = h;
    mask.assign(spec.count(), 0);
    sigma_a.assign(spec.count() * C, 0.f);
    sigma_s.assign(spec.count() * C, 0.f);
    q.assign(spec.count() * C, 0.f);
    phi.assign(spec.count() * C, 0.f);
  }
  void set(int i, int j, int k, double sa, double ss) {
    const std::size_t v = spec.index(i, j, k);
    mask[v] = 1;
    for (int c = 0; c < C; ++c) sigma_a[v * C + c] = float(sa), sigma_s[v * C + c] = float(ss);
  }
  DiffusionMedium medium() const {
    DiffusionMedium m;
    m.spec = spec;
    m.channels = C;
    m.mask = mask.data();
    m.sigma_a = sigma_a.data();
    m.sigma_s = sigma_s.data();
    m.eta_uniform = eta;
    return m;
  }
  // One thread unless asked: on this project's loaded 2-core machine OpenMP barriers cost more than
  // they save, and the result does not depend on it (checked below).
  DiffusionStats solve(double tol = 1e-6, int threads = 1) {
    DiffusionParams p;
    p.tolerance = tol;
    p.max_iterations = 200;
    p.threads = threads;
    return solve_diffusion(medium(), q.data(), phi.data(), false, p);
  }
};

// 1D reference: fluence in a stack of homogeneous layers (depth z from the lit surface), a plane
// source of S W/m^2 at depth z0, the Robin condition phi = 2 A D |dphi/dn| on both faces. On each
// interval between the surface, the source, the interfaces and the far face, phi = a cosh(k t) +
// b sinh(k t) with k = sqrt(sigma_a / D) and t the depth from the interval's start; the unknowns
// follow from the boundary conditions, continuity of phi and of D phi' at interfaces, and the jump
// D phi'(z0-) - D phi'(z0+) = S at the source: a small dense system, solved exactly.
struct Layer {
  double thickness, sigma_a, sigma_s;
};
struct Slab1D {
  double R = 0, T = 0, absorbed = 0;  // fractions of S: exitance through z = 0 and z = end, absorption
};
Slab1D slab_reference(const std::vector<Layer>& layers, double z0, double eta) {
  struct Piece {
    double start, len, D, k, sa;
  };
  std::vector<Piece> pieces;
  std::size_t source_after = 0;  // the source sits between pieces[source_after - 1] and [source_after]
  double z = 0;
  for (const Layer& l : layers) {
    const double D = 1.0 / (3.0 * (l.sigma_a + l.sigma_s)), k = std::sqrt(l.sigma_a / D);
    if (z0 > z && z0 < z + l.thickness) {
      pieces.push_back({z, z0 - z, D, k, l.sigma_a});
      source_after = pieces.size();
      pieces.push_back({z0, z + l.thickness - z0, D, k, l.sigma_a});
    } else {
      pieces.push_back({z, l.thickness, D, k, l.sigma_a});
    }
    z += l.thickness;
  }
  const std::size_t n = pieces.size(), N = 2 * n;
  std::vector<double> M(N * N, 0.0), rhs(N, 0.0);
  const double A = robin_coefficient(eta);
  std::size_t row = 0;
  // z = 0, outward normal -z: phi = 2 A D phi'.  a0 = 2 A D k b0.
  M[row * N + 0] = 1;
  M[row * N + 1] = -2 * A * pieces[0].D * pieces[0].k;
  ++row;
  for (std::size_t p = 0; p + 1 < n; ++p, row += 2) {
    const Piece& P = pieces[p];
    const double c = std::cosh(P.k * P.len), s = std::sinh(P.k * P.len);
    // phi continuous
    M[row * N + 2 * p] = c;
    M[row * N + 2 * p + 1] = s;
    M[row * N + 2 * p + 2] = -1;
    // D phi'(end of p) - D phi'(start of p+1) = S at the source, 0 at an interface
    M[(row + 1) * N + 2 * p] = P.D * P.k * s;
    M[(row + 1) * N + 2 * p + 1] = P.D * P.k * c;
    M[(row + 1) * N + 2 * p + 3] = -pieces[p + 1].D * pieces[p + 1].k;
    rhs[row + 1] = (p + 1 == source_after) ? 1.0 : 0.0;
  }
  {  // far face, outward normal +z: phi = -2 A D phi'
    const Piece& P = pieces[n - 1];
    const double c = std::cosh(P.k * P.len), s = std::sinh(P.k * P.len);
    M[row * N + N - 2] = c + 2 * A * P.D * P.k * s;
    M[row * N + N - 1] = s + 2 * A * P.D * P.k * c;
  }
  // Gaussian elimination with partial pivoting.
  for (std::size_t col = 0; col < N; ++col) {
    std::size_t piv = col;
    for (std::size_t r = col; r < N; ++r)
      if (std::abs(M[r * N + col]) > std::abs(M[piv * N + col])) piv = r;
    for (std::size_t c = 0; c < N; ++c) std::swap(M[col * N + c], M[piv * N + c]);
    std::swap(rhs[col], rhs[piv]);
    for (std::size_t r = col + 1; r < N; ++r) {
      const double f = M[r * N + col] / M[col * N + col];
      for (std::size_t c = col; c < N; ++c) M[r * N + c] -= f * M[col * N + c];
      rhs[r] -= f * rhs[col];
    }
  }
  std::vector<double> x(N);
  for (std::size_t r = N; r-- > 0;) {
    double s = rhs[r];
    for (std::size_t c = r + 1; c < N; ++c) s -= M[r * N + c] * x[c];
    x[r] = s / M[r * N + r];
  }
  Slab1D out;
  out.R = x[0] / (2 * A);
  const Piece& L = pieces[n - 1];
  out.T = (x[N - 2] * std::cosh(L.k * L.len) + x[N - 1] * std::sinh(L.k * L.len)) / (2 * A);
  for (std::size_t p = 0; p < n; ++p) {  // sigma_a * integral of phi
    const Piece& P = pieces[p];
    out.absorbed += P.sa * (x[2 * p] * std::sinh(P.k * P.len) + x[2 * p + 1] * (std::cosh(P.k * P.len) - 1)) / P.k;
  }
  return out;
}

// A slab of the given layers (top first) spanning the grid laterally, lit from +z by a sun of E
// W/m^2 at normal incidence through RSM texels of pitch h/2 on its top face; returns R and T per
// unit of the power that enters (Ft E), read at the centre column from the exitance L = J / pi.
struct SlabResult {
  double R, T, balance_error, injected_fraction;
  DiffusionStats stats;
};
SlabResult discrete_slab(const std::vector<Layer>& layers, double h, int lateral, double eta) {
  int nz = 0;
  std::vector<int> cells;
  for (const Layer& l : layers) {
    cells.push_back(int(std::lround(l.thickness / h)));
    nz += cells.back();
  }
  Problem pb({lateral, lateral, nz + 2}, h);
  pb.eta = eta;
  for (int i = 0; i < lateral; ++i)
    for (int j = 0; j < lateral; ++j) {
      int k = nz;  // top layer first, from k = nz down to 1
      for (std::size_t l = 0; l < layers.size(); ++l)
        for (int c = 0; c < cells[l]; ++c) pb.set(i, j, k--, layers[l].sigma_a, layers[l].sigma_s);
    }
  const double top = (nz + 1) * h, E = 2.0, pitch = 0.5 * h;
  std::vector<RsmTexel> texels;
  for (int a = 0; a < 2 * lateral; ++a)
    for (int b = 0; b < 2 * lateral; ++b) {
      RsmTexel t;
      t.position = glm::vec3(float((a + 0.5) * pitch), float((b + 0.5) * pitch), float(top));
      t.normal = glm::vec3(0, 0, 1);
      t.flux = glm::vec3(float(E * pitch * pitch));
      t.cos_theta = 1.f;
      t.triangle = -1;
      texels.push_back(t);
    }
  diffusion_sources(texels, pb.medium(), nullptr, 0, pb.q.data());
  SlabResult r;
  r.stats = pb.solve(1e-6);
  std::vector<float> L(pb.spec.count());
  diffusion_radiance(pb.medium(), pb.phi.data(), L.data());
  const double S = fresnel_transmittance(eta, 1.0) * E;
  const int c = lateral / 2;
  r.R = kPi * L[pb.spec.index(c, c, nz)] / S;
  r.T = kPi * L[pb.spec.index(c, c, 1)] / S;
  const DiffusionBalance bal = diffusion_balance(pb.medium(), pb.q.data(), pb.phi.data(), 0);
  r.balance_error = std::abs(bal.injected - bal.absorbed - bal.exitant) / bal.injected;
  r.injected_fraction = bal.injected / (S * std::pow(lateral * h, 2));  // every texel lands
  return r;
}

TEST(Diffusion, OneDimensionalReferenceMatchesTheClosedForm) {
  // The layered reference on one layer against the Green's function of -D phi'' + sigma_a phi =
  // S delta(z - z0) with Robin ends: phi(z) = S u1(min) u2(max) / (D W), u1 = sinh(kz) + k zb
  // cosh(kz), u2 = sinh(k(T-z)) + k zb cosh(k(T-z)), zb = 2 A D, W = u1' u2 - u1 u2' (at z = 0).
  const double sa = 30, ss = 1000, T = 0.01, z0 = 1.0 / (sa + ss), eta = 1.4;
  const double D = 1 / (3 * (sa + ss)), k = std::sqrt(sa / D), zb = 2 * robin_coefficient(eta) * D;
  auto u1 = [&](double z) { return std::sinh(k * z) + k * zb * std::cosh(k * z); };
  auto u2 = [&](double z) { return std::sinh(k * (T - z)) + k * zb * std::cosh(k * (T - z)); };
  const double W = k * u2(0) - u1(0) * (-k * std::cosh(k * T) - k * k * zb * std::sinh(k * T));
  const double A = robin_coefficient(eta);
  const double R = u1(0) * u2(z0) / (D * W) / (2 * A), Tr = u1(z0) * u2(T) / (D * W) / (2 * A);
  const Slab1D ref = slab_reference({{T, sa, ss}}, z0, eta);
  EXPECT_NEAR(ref.R, R, 1e-12 * R);
  EXPECT_NEAR(ref.T, Tr, 1e-12 * Tr);
  EXPECT_NEAR(ref.R + ref.T + ref.absorbed, 1.0, 1e-12);  // the continuous balance
}

TEST(Diffusion, PointSourceInAnInfiniteMedium) {
  // 64^3 voxels of 1 mm, 1 W in the centre voxel. sigma_tr = sqrt(3 sigma_a sigma_t') = 174 /m:
  // the grid's faces are 5.6 diffusion lengths away, and an image source behind them changes phi
  // at 12 voxels by e^-7.
  const int n = 64;
  const double h = 1e-3, sa = 10, ss = 1000;
  Problem pb({n, n, n}, h);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) pb.set(i, j, k, sa, ss);
  const int c = n / 2;
  pb.q[pb.spec.index(c, c, c)] = float(1.0 / (h * h * h));
  const DiffusionStats st = pb.solve(1e-6);
  ASSERT_TRUE(st.converged) << st.residual;
  const double D = 1 / (3 * (sa + ss)), str = std::sqrt(sa / D);
  double worst = 0;
  // Along an axis, a face diagonal and a body diagonal, from 5 to 12 voxels. Closer in, the
  // lattice Green's function of the 7-point stencil departs from 1/r (6% at 3 voxels on an axis,
  // 3.5% at 4); further out the discrete decay rate's O((sigma_tr h)^2) error adds up.
  const int dirs[3][3] = {{1, 0, 0}, {1, 1, 0}, {1, 1, 1}};
  for (const auto& d : dirs)
    for (int s = 2; s <= 16; ++s) {
      const int i = c + s * d[0], j = c + s * d[1], k = c + s * d[2];
      const double r = h * s * std::sqrt(double(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]));
      if (r < 5 * h || r > 12 * h) continue;
      const double exact = std::exp(-str * r) / (4 * kPi * D * r);
      const double err = std::abs(pb.phi[pb.spec.index(i, j, k)] - exact) / exact;
      worst = std::max(worst, err);
    }
  std::printf("point source: worst relative error %.4f (5 to 12 voxels)\n", worst);
  EXPECT_LT(worst, 0.03);
}

TEST(Diffusion, SlabReflectanceAndTransmittance) {
  // A 10 mm slab on 64 x 64 lateral voxels of 1 mm (the edges are 10 diffusion lengths from the
  // centre column), eta 1.4, sigma_tr = 304 /m, source one reduced mean free path deep.
  const double sa = 30, ss = 1000, eta = 1.4;
  const SlabResult d = discrete_slab({{0.01, sa, ss}}, 1e-3, 64, eta);
  const Slab1D ref = slab_reference({{0.01, sa, ss}}, 1.0 / (sa + ss), eta);
  std::printf("slab: R %.5f (closed form %.5f), T %.5f (closed form %.5f)\n", d.R, ref.R, d.T, ref.T);
  ASSERT_TRUE(d.stats.converged);
  EXPECT_NEAR(d.R, ref.R, 0.02 * ref.R);
  EXPECT_NEAR(d.T, ref.T, 0.03 * ref.T);
  EXPECT_NEAR(d.injected_fraction, 1.0, 1e-5);
  EXPECT_LT(d.balance_error, 1e-4);
}

TEST(Diffusion, TwoLayerSlab) {
  // 4 mm of a dense, absorbing layer over 6 mm of a lighter one (D and sigma_a jump by 2x and 6x).
  const std::vector<Layer> layers = {{0.004, 30, 1000}, {0.006, 5, 500}};
  const double eta = 1.3;
  const SlabResult d = discrete_slab(layers, 1e-3, 64, eta);
  const Slab1D ref = slab_reference(layers, 1.0 / 1030, eta);
  std::printf("two layers: R %.5f (closed form %.5f), T %.5f (closed form %.5f)\n", d.R, ref.R, d.T, ref.T);
  ASSERT_TRUE(d.stats.converged);
  EXPECT_NEAR(d.R, ref.R, 0.02 * ref.R);
  EXPECT_NEAR(d.T, ref.T, 0.03 * ref.T);
}

TEST(Diffusion, SlabErrorFallsAsTheGridIsRefined) {
  const double sa = 30, ss = 1000, eta = 1.4;
  const Slab1D ref = slab_reference({{0.01, sa, ss}}, 1.0 / (sa + ss), eta);
  double previous = 1e9;
  // 48 mm laterally at every resolution: the edges are 7 diffusion lengths from the centre column.
  for (double h : {2e-3, 1e-3, 0.5e-3}) {
    const SlabResult d = discrete_slab({{0.01, sa, ss}}, h, int(std::lround(0.048 / h)), eta);
    const double err = std::abs(d.T - ref.T) / ref.T + std::abs(d.R - ref.R) / ref.R;
    std::printf("slab h = %.1f mm: R %.5f T %.5f (%.5f %.5f) |dT|/T + |dR|/R = %.5f, %d its\n", h * 1e3, d.R, d.T,
                ref.R, ref.T, err, d.stats.iterations);
    EXPECT_LT(err, 0.75 * previous) << "h " << h;
    previous = err;
  }
}

TEST(Diffusion, EnergyBalanceOnAHeterogeneousSphere) {
  // A sphere of random per-voxel, per-channel coefficients and IORs, lit by texels over its top
  // half: injected = absorbed + exitant for the discrete solution, to the solver's tolerance.
  const int n = 40, C = 3;
  const double h = 1e-3, R = 18.5 * h;
  Problem pb({n, n, n}, h, C);
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> ua(1, 60), us(200, 3000), ue(1.0f, 1.6f);
  std::vector<float> eta(pb.spec.count(), 1.f);
  const glm::dvec3 centre(0.5 * n * h);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        if (glm::length(pb.spec.centre(i, j, k) - centre) > R) continue;
        const std::size_t v = pb.spec.index(i, j, k);
        pb.mask[v] = 1;
        eta[v] = ue(rng);
        for (int c = 0; c < C; ++c) pb.sigma_a[v * C + c] = ua(rng), pb.sigma_s[v * C + c] = us(rng);
      }
  std::vector<RsmTexel> texels;
  for (int a = 0; a < 200; ++a) {
    const double th = 0.5 * kPi * (a % 20) / 20.0, ph = 2 * kPi * (a / 20) / 10.0;
    const glm::dvec3 nrm(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
    RsmTexel t;
    t.position = glm::vec3(centre + nrm * R);
    t.normal = glm::vec3(nrm);
    t.cos_theta = float(nrm.z);
    t.flux = glm::vec3(1e-3f, 2e-3f, 0.5e-3f);
    t.triangle = -1;
    texels.push_back(t);
  }
  DiffusionMedium m = pb.medium();
  m.eta = eta.data();
  diffusion_sources(texels, m, nullptr, 0, pb.q.data());
  DiffusionParams p;
  p.tolerance = 1e-6;
  p.max_iterations = 200;
  p.threads = 1;
  const DiffusionStats st = solve_diffusion(m, pb.q.data(), pb.phi.data(), false, p);
  ASSERT_TRUE(st.converged) << st.residual;
  for (int c = 0; c < C; ++c) {
    const DiffusionBalance b = diffusion_balance(m, pb.q.data(), pb.phi.data(), c);
    std::printf("balance c%d: injected %.6e absorbed %.6e exitant %.6e\n", c, b.injected, b.absorbed, b.exitant);
    EXPECT_NEAR(b.absorbed + b.exitant, b.injected, 1e-4 * b.injected);
  }
  // Two threads solve the three channels side by side (DiffusionSolver): the same bits, from a new
  // solver and from one whose operator and scratch are kept (the second solve reuses them), and a
  // cancel from the calling thread stops every channel and throws Cancelled.
  p.threads = 2;
  DiffusionSolver solver;
  for (int round = 0; round < 2; ++round) {
    std::vector<float> two(pb.phi.size(), 0.f);
    ASSERT_TRUE(solver.solve(m, pb.q.data(), two.data(), false, p).converged);
    EXPECT_EQ(0, std::memcmp(two.data(), pb.phi.data(), two.size() * sizeof(float))) << "round " << round;
  }
  StopNow stop;
  std::vector<float> partial(pb.phi.size(), 0.f);
  EXPECT_THROW(solver.solve(m, pb.q.data(), partial.data(), false, p, &stop), Cancelled);
  for (float x : partial) ASSERT_TRUE(std::isfinite(x));
}

TEST(Diffusion, WarmStartDeterminismVcyclesAndCancel) {
  // 42^3 (44^3 padded, over the 2^16 voxels below which the kernels run on one thread), so the
  // two-thread solve really runs in parallel on the finest level.
  const int n = 42;
  const double h = 1e-3;
  Problem pb({n, n, n}, h);
  for (int i = 2; i < n - 2; ++i)
    for (int j = 2; j < n - 2; ++j)
      for (int k = 2; k < n - 2; ++k) pb.set(i, j, k, 10 + i, 800 + 20 * k);
  for (int i = 4; i < 12; ++i) pb.q[pb.spec.index(i, 16, n - 3)] = 1e9f;
  for (int i = 2; i < 9; ++i) pb.mask[pb.spec.index(i, 20, 20)] = 0;  // a hole: spans with gaps
  DiffusionParams p;
  p.tolerance = 1e-5;
  const DiffusionMedium m = pb.medium();
  std::vector<float> cold(pb.phi.size(), 0.f), two(pb.phi.size(), 0.f), vc(pb.phi.size(), 0.f);
  p.threads = 1;
  const DiffusionStats s1 = solve_diffusion(m, pb.q.data(), cold.data(), false, p);
  p.threads = 2;
  solve_diffusion(m, pb.q.data(), two.data(), false, p);
  p.threads = 1;
  EXPECT_EQ(cold, two) << "results depend on the thread count";
  // The previous frame's solution with the light 2% brighter: fewer iterations than from zero.
  std::vector<float> q2 = pb.q;
  for (float& x : q2) x *= 1.02f;
  std::vector<float> warm = cold;
  const DiffusionStats s2 = solve_diffusion(m, q2.data(), warm.data(), true, p);
  std::printf("cold %d iterations, warm %d\n", s1.iterations, s2.iterations);
  EXPECT_TRUE(s2.converged);
  EXPECT_LT(s2.iterations, s1.iterations);
  const DiffusionStats s3 = solve_diffusion(m, pb.q.data(), cold.data(), true, p);
  EXPECT_EQ(s3.iterations, 0);  // already converged
  // Plain V-cycles reach the same solution.
  p.krylov = false;
  p.max_iterations = 200;
  const DiffusionStats s4 = solve_diffusion(m, pb.q.data(), vc.data(), false, p);
  std::printf("v-cycles: %d\n", s4.iterations);
  ASSERT_TRUE(s4.converged);
  float peak = 0.f;
  for (float x : cold) peak = std::max(peak, x);
  for (std::size_t v = 0; v < vc.size(); ++v) ASSERT_NEAR(vc[v], cold[v], 1e-3 * cold[v] + 1e-4 * peak);
  StopNow stop;
  EXPECT_THROW(solve_diffusion(m, pb.q.data(), vc.data(), false, p, &stop), Cancelled);
}

TEST(Diffusion, BackLitBoxThroughThePipeline) {
  // The CPU stages a bake runs, on a mesh: a 48 x 48 x 10 mm box voxelized at 64 voxels on its
  // longest axis (0.75 mm voxels: the medium is solid | surface, 14 voxels thick), a sun from
  // above through render_rsm, diffusion_sources, the solve, the exitance and sample_points at the
  // centres of the top and bottom faces. Against the slab's closed form for the medium's discrete
  // thickness, read as radiance L = Ft E R / pi (top) and Ft E T / pi (bottom). Measured: 0.05 %
  // (top) and 0.2 % (bottom); the tolerance (2 %) leaves room for the surface sampling (trilinear
  // between the boundary voxels and the ones half a voxel further in, a bias of order h |grad L|)
  // and the lateral edges, 7 diffusion lengths away.
  const double sa = 30, ss = 1000, eta = 1.4, E = 5.0;
  const testing::TestMesh box = testing::box_mesh(glm::dvec3(0.0), glm::dvec3(0.048, 0.048, 0.010));
  VoxelizeParams vp;
  vp.resolution = 64;
  const SolidGrid grid = voxelize(box.view(), vp);
  const GridSpec& spec = grid.spec;
  Problem pb(spec.dims, spec.voxel_size);
  pb.spec = spec;
  pb.eta = eta;
  int zlo = spec.dims.z, zhi = -1;
  for (int i = 0; i < spec.dims.x; ++i)
    for (int j = 0; j < spec.dims.y; ++j)
      for (int k = 0; k < spec.dims.z; ++k)
        if (grid.solid[spec.index(i, j, k)] | grid.surface[spec.index(i, j, k)]) {
          pb.set(i, j, k, sa, ss);
          zlo = std::min(zlo, k), zhi = std::max(zhi, k);
        }
  Light sun;
  sun.direction = {0, 0, -1};
  sun.strength = E;
  RsmParams rp;
  rp.factor = 2;
  diffusion_sources(render_rsm(box.view(), sun, spec, rp), pb.medium(), nullptr, 0, pb.q.data());
  ASSERT_TRUE(pb.solve(1e-5).converged);
  std::vector<float> L(spec.count());
  diffusion_radiance(pb.medium(), pb.phi.data(), L.data());
  const float points[6] = {0.024f, 0.024f, 0.010f, 0.024f, 0.024f, 0.0f};
  float out[2];
  sample_points(spec, 1, L.data(), pb.mask.data(), points, 2, out);
  // The medium spans voxels zlo..zhi; the sun's texels land on the top face of the mesh, which lies
  // inside voxel zhi, so the source depth is measured from the mesh's top face.
  const double top = spec.origin.z + (zhi + 1) * spec.voxel_size, bottom = spec.origin.z + zlo * spec.voxel_size;
  const double lift = top - 0.010;  // the discrete surface lies this far above the mesh's
  const Slab1D ref = slab_reference({{top - bottom, sa, ss}}, lift + 1.0 / (sa + ss), eta);
  const double S = fresnel_transmittance(eta, 1.0) * E;
  const double L_top = S * ref.R / kPi, L_bottom = S * ref.T / kPi;
  std::printf("box: %d voxels thick; top L %.5f (slab %.5f), bottom L %.5f (slab %.5f)\n", zhi - zlo + 1, out[0], L_top,
              out[1], L_bottom);
  EXPECT_NEAR(out[0], L_top, 0.02 * L_top);
  EXPECT_NEAR(out[1], L_bottom, 0.02 * L_bottom);

  // The same through diffusion_stage, from a Medium (sigma_t, albedo): the same volume.
  const std::vector<Medium> media = {grey_medium(sa, ss, eta)};
  const std::vector<Light> lights = {sun};
  const MeshView mv = box.view();
  DiffusionStageInput in;
  in.mesh = &mv;
  in.lights = &lights;
  in.media = &media;
  in.spec = spec;
  in.mask = pb.mask.data();
  in.channels = 1;
  DiffusionParams p;
  p.tolerance = 1e-5;
  p.threads = 1;
  std::vector<float> phi(spec.count(), 0.f), L2(spec.count(), 0.f);
  ASSERT_TRUE(diffusion_stage(in, p, nullptr, phi.data(), false, L2.data()).converged);
  float peak = 0.f;
  for (float x : L) peak = std::max(peak, x);
  for (std::size_t v = 0; v < L.size(); ++v) ASSERT_NEAR(L2[v], L[v], 1e-4 * peak) << v;

  // With a scratch kept between calls (a DiffusionState's): the same bits, on the same arrays, even
  // when what they held is garbage (every element is overwritten or cleared).
  DiffusionStageScratch kept;
  const float* sigma_a0 = nullptr;
  const float* sources0 = nullptr;
  for (int frame = 0; frame < 2; ++frame) {
    std::vector<float> phi3(spec.count(), 0.f), L3(spec.count(), 0.f);
    ASSERT_TRUE(diffusion_stage(in, p, nullptr, phi3.data(), false, L3.data(), nullptr, nullptr, &kept).converged);
    EXPECT_EQ(0, std::memcmp(L3.data(), L2.data(), L2.size() * sizeof(float))) << "frame " << frame;
    if (frame == 0) {
      sigma_a0 = kept.medium.sigma_a.data();
      sources0 = kept.sources.data();
      for (std::vector<float>* a : {&kept.medium.sigma_a, &kept.medium.sigma_s, &kept.sources})
        std::fill(a->begin(), a->end(), std::numeric_limits<float>::quiet_NaN());
    } else {
      EXPECT_EQ(kept.medium.sigma_a.data(), sigma_a0);
      EXPECT_EQ(kept.sources.data(), sources0);
    }
  }
  // A grid under a quarter of the size gives the big arrays back.
  DiffusionStageInput small = in;
  small.spec.dims = {2, 2, 2};
  const std::vector<std::uint8_t> small_mask(8, 1);
  small.mask = small_mask.data();
  const std::size_t big = kept.medium.sigma_a.capacity();
  stage_medium(small, kept.medium);
  EXPECT_LT(kept.medium.sigma_a.capacity(), big);
  EXPECT_EQ(kept.medium.sigma_a.size(), 8u);
}

TEST(Diffusion, RejectsBadInput) {
  Problem pb({4, 4, 4}, 1e-3);
  pb.set(1, 1, 1, 1, 100);
  DiffusionMedium m = pb.medium();
  pb.sigma_a[pb.spec.index(1, 1, 1)] = -1;
  EXPECT_THROW(solve_diffusion(m, pb.q.data(), pb.phi.data(), false), InvalidArgument);
  pb.sigma_a[pb.spec.index(1, 1, 1)] = 1;
  m.eta_uniform = 0.5;
  EXPECT_THROW(solve_diffusion(m, pb.q.data(), pb.phi.data(), false), InvalidArgument);
  m.eta_uniform = 1.4;
  pb.q[0] = std::nanf("");
  EXPECT_THROW(solve_diffusion(m, pb.q.data(), pb.phi.data(), false), InvalidArgument);
}

TEST(Diffusion, CoefficientsFromMedia) {
  GridSpec spec;
  spec.dims = {3, 2, 2};
  spec.voxel_size = 0.01;
  std::vector<std::uint8_t> mask(spec.count(), 1);
  mask[0] = 0;
  Medium a, b;
  a.sigma_t = {100.f, 200.f, 400.f};
  a.albedo = {0.9f, 0.5f, 0.f};
  a.anisotropy = 0.5f;
  a.ior = 1.3f;
  b.sigma_t = {10.f, 10.f, 10.f};
  b.albedo = {0.99f, 0.99f, 0.99f};
  b.ior = 1.5f;
  std::vector<std::int32_t> ids(spec.count(), 0);
  for (std::size_t v = 6; v < spec.count(); ++v) ids[v] = 1;
  ids[2] = -1;  // no medium id: medium 0, for the IOR as for the coefficients (build_sigma's rule)
  std::vector<float> sa(spec.count() * 3), ss(spec.count() * 3), eta(spec.count());
  diffusion_coefficients({a, b}, ids.data(), nullptr, spec, mask.data(), 3, 0.01, sa.data(), ss.data(), eta.data());
  EXPECT_FLOAT_EQ(sa[3 * 2 + 0], 100 * (1 - 0.9f + 0.01f));
  EXPECT_FLOAT_EQ(eta[2], 1.3f);
  EXPECT_EQ(sa[0], 0.f);
  EXPECT_EQ(eta[0], 1.f);
  EXPECT_FLOAT_EQ(sa[3 * 1 + 0], 100 * (1 - 0.9f + 0.01f));
  EXPECT_FLOAT_EQ(sa[3 * 1 + 2], 400 * (1 + 0.01f));
  EXPECT_FLOAT_EQ(ss[3 * 1 + 0], 100 * 0.9f * 0.5f);
  EXPECT_FLOAT_EQ(ss[3 * 1 + 1], 200 * 0.5f * 0.5f);
  EXPECT_FLOAT_EQ(eta[1], 1.3f);
  EXPECT_FLOAT_EQ(sa[3 * 7 + 1], 10 * (1 - 0.99f + 0.01f));
  EXPECT_FLOAT_EQ(ss[3 * 7 + 1], 10 * 0.99f);
  EXPECT_FLOAT_EQ(eta[7], 1.5f);
}

// The exitance does not depend on how the surface lies on the grid (diffusion.h, "Staircase"). A
// back-lit slab, tilted about x by 15, 30 and 45 degrees with the sun tilted with it, goes through
// the bake's stage (index-matched boundary, 64 voxels) and is sampled at two points on its lit face
// and two on its unlit face, against the axis-aligned slab. Two regimes:
//  * subsurface-like, D << h: 40 x 40 x 8 mm, sigma_a 30, sigma_s' 1000 /m (D / h = 0.5). Each point
//    is checked. Measured (2026-12-22): lit 0.94-1.05, unlit 0.99-1.16. The full staircase factor
//    (weight 1) gives 1.23-1.37 at 15 degrees, and the IOR 1.4 boundary without it 0.80-0.88.
//  * volume-like, D > h: 100 x 100 x 30 mm, sigma_t 88 /m, albedo 0.95 (D / h = 2.4). The mean of the
//    four points is checked, because a long staircase step at 15 degrees scatters single points by
//    +-20 %. Measured: means 1.12, 1.05, 1.11. Without the factor (weight 0) they are 0.91, 0.82 and
//    0.79.
TEST(Diffusion, TiltedSlabEmitsAsTheAlignedOne) {
  auto emitted = [&](double sa, double ss, double half_width, double half_thickness, double degrees) {
    const std::vector<Medium> media = {grey_medium(sa, ss, 1.4)};
    const double a = degrees * kPi / 180, c = std::cos(a), s = std::sin(a);
    auto turn = [&](glm::dvec3 p) { return glm::dvec3(p.x, c * p.y - s * p.z, s * p.y + c * p.z); };
    const double W = half_width, T = half_thickness;
    testing::TestMesh box = testing::box_mesh(glm::dvec3(-W, -W, -T), glm::dvec3(W, W, T));
    for (std::size_t i = 0; i < box.vertices.size(); i += 3) {
      const glm::dvec3 p = turn({box.vertices[i], box.vertices[i + 1], box.vertices[i + 2]});
      box.vertices[i] = float(p.x), box.vertices[i + 1] = float(p.y), box.vertices[i + 2] = float(p.z);
    }
    VoxelizeParams vp;
    vp.resolution = 64;
    const SolidGrid grid = voxelize(box.view(), vp);
    const std::vector<std::uint8_t> mask = testing::medium_mask(grid);
    Light sun;
    const glm::dvec3 d = turn({0, 0, -1});
    sun.direction = {float(d.x), float(d.y), float(d.z)};
    sun.strength = 5.0f;
    const std::vector<Light> lights = {sun};
    const MeshView mv = box.view();
    DiffusionStageInput in;
    in.mesh = &mv;
    in.lights = &lights;
    in.media = &media;
    in.spec = grid.spec;
    in.mask = mask.data();
    in.channels = 1;
    in.index_matched = true;
    DiffusionParams p;
    p.tolerance = 1e-5;
    p.threads = 1;
    std::vector<float> phi(mask.size(), 0.f), L(mask.size(), 0.f);
    EXPECT_TRUE(diffusion_stage(in, p, nullptr, phi.data(), false, L.data()).converged);
    const glm::dvec3 at[4] = {{0, 0, T}, {W / 4, 0.15 * W, T}, {0, 0, -T}, {-W / 5, 0.3 * W, -T}};
    float points[12], out[4];
    for (int q = 0; q < 4; ++q) {
      const glm::dvec3 w = turn(at[q]);
      points[3 * q] = float(w.x), points[3 * q + 1] = float(w.y), points[3 * q + 2] = float(w.z);
    }
    sample_points(grid.spec, 1, L.data(), mask.data(), points, 4, out);
    return std::vector<double>(out, out + 4);
  };
  const std::vector<double> flat = emitted(30, 1000, 0.02, 0.004, 0), thick = emitted(4.4, 83.6, 0.05, 0.015, 0);
  for (double L : flat) ASSERT_GT(L, 0);
  for (double L : thick) ASSERT_GT(L, 0);
  for (double degrees : {15.0, 30.0, 45.0}) {
    const std::vector<double> tilted = emitted(30, 1000, 0.02, 0.004, degrees);
    std::printf("D << h, tilt %.0f: lit %.3f %.3f, unlit %.3f %.3f of the aligned slab\n", degrees, tilted[0] / flat[0],
                tilted[1] / flat[1], tilted[2] / flat[2], tilted[3] / flat[3]);
    for (int q = 0; q < 2; ++q) EXPECT_NEAR(tilted[q] / flat[q], 1.0, 0.10) << degrees << " lit " << q;
    // The unlit side carries the staircase's error of the sources too: at 2 / (3 sigma_t') (the
    // bake's cosine entry) they sit one voxel under the lit staircase, and the 45-degree slab's
    // unlit side reads 1.20 (1.16 with the sources at 1 / sigma_t').
    for (int q = 2; q < 4; ++q) EXPECT_NEAR(tilted[q] / flat[q], 1.0, 0.22) << degrees << " unlit " << q;
    const std::vector<double> vol = emitted(4.4, 83.6, 0.05, 0.015, degrees);
    double mean = 0;
    for (int q = 0; q < 4; ++q) mean += vol[q] / thick[q] / 4;
    std::printf("D > h, tilt %.0f: mean of the four points %.3f of the aligned slab\n", degrees, mean);
    EXPECT_NEAR(mean, 1.0, 0.15) << degrees << " volume-like";
  }
}

}  // namespace
}  // namespace lucent
