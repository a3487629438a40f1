// The diffusion model (issue 11): the steady diffusion equation on the bake's voxel grid,
//   -div(D grad phi) + sigma_a phi = q,   D = 1 / (3 sigma_t'),   sigma_t' = sigma_a + sigma_s',
// per channel, on the medium voxels (the mask), with the partial-current (Robin) boundary condition
// on every face between a medium voxel and the outside:
//   phi = 2 A D (-n . grad phi),   A = (1 + F_dr(eta)) / (1 - F_dr(eta))
// (Groenhuis et al. 1983; Jensen et al. 2001 Eq. 6; d'Eon & Irving 2011 Sec. 3), i.e. the fluence
// extrapolates to zero at the distance z_b = 2 A D outside the surface. F_dr is the diffuse Fresnel
// reflectance of fresnel.h (Egan & Hilgeman fit). The light that leaves through the surface is the
// net flux there, J = -D n . grad phi = phi_surface / (2 A) (Fick's law with the condition above).
//
// Discretization (cell-centred finite volumes, second order in the interior): each voxel balances
// the flux through its six faces against absorption and sources. A face between medium voxels a
// and b conducts D_ab (phi_a - phi_b) / h per unit area with the harmonic mean
// D_ab = 2 D_a D_b / (D_a + D_b) (flux continuity across an interface between two media); a face
// to the outside, with the surface on the face half a voxel from the centre, conducts
//   J = phi_v / (2 A + h / (2 D)) = 2 D phi_v / (h + 4 A D)        (eliminating phi_surface)
// per unit area. The scheme is conservative: injected power = absorbed + exitant exactly, up to the
// solver's residual (diffusion_balance).
//
// Emission: the pipeline shades the surface with emission radiance L sampled from the voxels
// (radiance.h, sample_points). A Lambertian exitance J leaves as L = J / pi, and every medium voxel
// stores L = J_v / pi with J_v = 2 D_v phi_v / (h + 4 A_v D_v), the exitance one of its faces
// carries if it lies on the surface. On boundary voxels that is the exitance of the model; interior
// voxels hold the same expression so that trilinear sampling at the surface, which also draws on the
// voxels half a voxel inside, sees a smooth field (a bias of order h |grad L| that vanishes as the
// grid is refined).
//
// Staircase: on the grid a smooth surface with unit normal n is a staircase of voxel faces with
// |n|_1 = |n_x| + |n_y| + |n_z| times its area (n from the mask's gradient over the 3x3x3
// neighbourhood; 1 on axis-aligned faces and deep inside, up to sqrt 3). Where the fluence is nearly
// uniform across a boundary voxel (D >~ h: volumes, long radii at fine grids) each face leaks its
// share and the exitance per unit of true surface is |n|_1 J_v. Where D << h the boundary is close
// to Dirichlet, the flux follows the gradient inside rather than the number of faces, and |n|_1
// makes a tilted surface 22-47 % too bright. So L = (1 + w (|n|_1 - 1)) J_v / pi with w from D / h:
// 0 below 0.4, 1 above 1.2 (staircase_weight). Measured on a back-lit slab tilted 15-45 degrees in
// both regimes (test_diffusion.cpp, TiltedSlabEmitsAsTheAlignedOne; docs/model.md).
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "lucent/grid.h"
#include "lucent/interrupt.h"
#include "lucent/multigrid.h"
#include "lucent/rsm.h"

namespace lucent {

// The medium as the solver sees it: views of the caller's arrays, channels last (grid.h).
struct DiffusionMedium {
  GridSpec spec;
  int channels = 1;                    // C >= 1
  const std::uint8_t* mask = nullptr;  // spec.count() flags: the medium voxels
  const float* sigma_a = nullptr;      // spec.count()*C absorption, 1/m, finite >= 0 on the mask
  const float* sigma_s = nullptr;      // spec.count()*C reduced scattering sigma_s (1 - g), 1/m, >= 0
  const float* eta = nullptr;          // spec.count() relative IORs in [1, 4], or nullptr for eta_uniform
  double eta_uniform = 1.4;
  // The sources' depth in units of 1 / sigma_t' (diffusion_sources): entry_depth per voxel
  // (spec.count() values in (0, 1]) or nullptr for entry_depth_uniform. Cycles' random walk starts
  // in a cosine-distributed direction into the surface whatever the light's direction, and a free
  // flight of mean 1 / sigma_t' along a direction of mean cosine 2/3 ends at a mean depth
  // 2 / (3 sigma_t'): kCosineEntryDepth (docs/model.md, "Source depth").
  const float* entry_depth = nullptr;
  double entry_depth_uniform = 1.0;
};

// The mean depth of a cosine lobe's first event, in units of the mean free path.
constexpr double kCosineEntryDepth = 2.0 / 3.0;

struct DiffusionParams {
  double tolerance = 1e-4;  // stop when ||b - A phi||_2 <= tolerance ||b||_2 (per channel)
  int max_iterations = 60;  // cap on CG iterations (or V-cycles) per channel
  bool krylov = true;       // CG preconditioned by one V-cycle; false: plain V-cycles
  int sweeps = 2;           // red-black Gauss-Seidel sweeps before and after each level's correction
  int coarse_sweeps = 8;    // symmetric sweeps on the coarsest level
  int threads = 0;          // 0: OpenMP default; results never depend on it
};

struct DiffusionStats {
  int iterations = 0;     // the largest over channels
  double residual = 0.0;  // the largest relative residual over channels
  bool converged = true;  // every channel reached the tolerance
};

// Extrapolation coefficient A = (1 + F_dr) / (1 - F_dr) of the Robin condition above (eta in [1, 4]).
double robin_coefficient(double eta);

// D = 1 / (3 sigma_t') with sigma_t' = sigma_a + sigma_s' floored at 1e-3 / h: a voxel with almost
// no extinction is treated as one whose mean free path is 1000 voxels (diffusion does not hold
// there anyway, and an infinite D would make the system singular).
double diffusion_coefficient(double sigma_a, double sigma_s, double voxel_size);

// Throws InvalidArgument naming the first bad input (dims, voxel size, null arrays, NaN, negative
// coefficients, eta outside [1, 4]).
void validate_diffusion_medium(const DiffusionMedium& m);

// Sources from RSM texels (W/m^3, added to q: spec.count()*C). Texel i brings the power
// Ft(eta, cos_i) flux_i into the medium (flux per channel; its Rec. 709 luminance when C = 1);
// the first scattering happens about one reduced mean free path inside, so it is deposited at
// position - normal * entry_depth / sigma_t' (sigma_t' and entry_depth of the voxel the texel lands
// in, per channel),
// trilinearly over the medium voxels around that point (weights renormalized over medium voxels,
// so the power is kept exactly). Where that point is not in the medium (a part thinner than the
// depth) the depth is halved up to three times, then the texel's own voxel is used, then half-voxel
// steps along -normal up to two voxels; a texel that still finds no medium is dropped. eta: the IOR
// of the texel's triangle (triangle_eta, num_triangles entries) or, with nullptr, the medium's.
// Serial in texel order: deterministic.
void diffusion_sources(const std::vector<RsmTexel>& texels, const DiffusionMedium& m, const float* triangle_eta,
                       std::size_t num_triangles, float* q);

// Solves for phi (spec.count()*C, W/m^2; 0 outside the mask). With warm_start, phi holds the
// initial guess (the previous frame's solution during live preview; it must be finite); otherwise
// the solve starts from 0. q: spec.count()*C sources, W/m^3, finite. Polls the interrupter between
// iterations (throws Cancelled, phi then holds the last iterate); never throws from inside a
// parallel region. Bitwise deterministic for any thread count.
DiffusionStats solve_diffusion(const DiffusionMedium& m, const float* q, float* phi, bool warm_start,
                               const DiffusionParams& params = {}, Interrupter* interrupter = nullptr);

// The same solve as a reusable object: it keeps its multigrid levels and scratch between calls,
// so a live preview that solves every frame on a grid of the same size allocates nothing after the
// first frame (fresh pages cost microseconds each on this project's virtual machines), and when
// the medium is the previous call's (same grid, mask, coefficients and IORs, compared by a 64-bit
// fingerprint) it reuses the operator and its hierarchy instead of rebuilding them.
// With several threads and channels, the channels are solved side by side, one thread each (those
// left over from an even split first, one at a time, on every thread).
class DiffusionSolver {
 public:
  DiffusionStats solve(const DiffusionMedium& m, const float* q, float* phi, bool warm_start,
                       const DiffusionParams& params = {}, Interrupter* interrupter = nullptr);

 private:
  // One channel's solve vectors; one set per channel solved at once.
  struct ChannelScratch {
    mg::Workspace work;
    std::vector<float> bq, xf, r, e, z, p, Ap;
    std::vector<double> x, b, rd;
    void zero() {
      for (std::vector<float>* a : {&bq, &xf, &r, &e, &z, &p, &Ap}) std::fill(a->begin(), a->end(), 0.f);
      for (std::vector<double>* a : {&x, &b, &rd}) std::fill(a->begin(), a->end(), 0.0);
      work.zero();
    }
  };
  // stop(iteration) -> true to stop; called between iterations.
  template <class Stop>
  DiffusionStats solve_channel(const DiffusionMedium& m, int c, const float* q, float* phi, bool warm_start,
                               const DiffusionParams& params, bool same_medium, ChannelScratch& scratch, int threads,
                               Stop&& stop);

  std::vector<std::vector<mg::Level>> levels_;  // per channel
  std::vector<ChannelScratch> scratch_;
  std::uint64_t fingerprint_ = 0;
  bool has_medium_ = false;
};

// Emission radiance L = J / pi per voxel and channel (see the note at the top), 0 outside the mask;
// radiance: spec.count()*C. Never NaN, Inf or denormal.
void diffusion_radiance(const DiffusionMedium& m, const float* phi, float* radiance);

// out = the discrete operator of one channel as the finest multigrid level (multigrid.h), every row
// divided by h: conductance D_ab between medium neighbours, e = sigma_a h^2 + sum over boundary
// faces of 2 D h / (h + 4 A D). Its right-hand side is q h^2. Used by both backends. out.inv holds
// scratch (each voxel's D) until mg::finalize or mg::build_hierarchy sets it.
void diffusion_operator(const DiffusionMedium& m, int channel, mg::Level& out);

// Power bookkeeping of one channel, watts: injected sum q h^3, absorbed sum sigma_a phi h^3, and
// exitant = the flux through every boundary face, sum J h^2. For a converged solve
// injected = absorbed + exitant to about the solver tolerance.
struct DiffusionBalance {
  double injected = 0, absorbed = 0, exitant = 0;
};
DiffusionBalance diffusion_balance(const DiffusionMedium& m, const float* q, const float* phi, int channel);

}  // namespace lucent
