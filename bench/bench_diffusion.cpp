// Time per diffusion solve (diffusion.h) at 64^3 on this machine: a sphere of heterogeneous
// skin-like medium (red scatters far, blue little) filling the grid, lit from above by sun texels,
// three channels, the solver's default tolerance (1e-4) unless given. Reports the first frame (a new
// DiffusionSolver, phi from zero: operator, hierarchy and fresh scratch included), the next
// live-preview frame (the same solver, the light 3% brighter, the previous phi as the start; the
// medium is unchanged so the operator is reused), and the stages around them. Built as lucent_bench_diffusion; run from
// the build tree:
//   build/native/lucent_bench_diffusion [resolution] [threads] [repeats] [sweeps] [tolerance]
// (LUCENT_BENCH_GPU=1 adds the first-frame solve on the GPU backend.)
// With --convergence MESH.ply, instead: the diffusion model's radiance at the mesh's vertices
// (scaled to 10 cm, lit by a sun, one grey channel, through diffusion_stage and sample_points) at
// 32, 48, 64, 96 and 128 voxels against its own solution at 192, as relative L1: the error of a
// discretization that converges falls as the grid is refined.
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "lucent/diffusion.h"
#include "lucent/diffusion_stage.h"
#include "lucent/gpu.h"
#include "lucent/gpu_diffusion.h"
#include "lucent/radiance.h"
#include "lucent/voxelize.h"
#include "voxel_test_meshes.h"

using namespace lucent;
using Clock = std::chrono::steady_clock;

// Thread CPU time, which the load of the other users of this shared 2-core machine barely affects
// (docs/model.md, "Stage times"); with threads = 1 it is the cost of the stage.
static double cpu_now() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}
struct Timer {
  Clock::time_point wall = Clock::now();
  double cpu = cpu_now();
};
static double ms(const Timer& t) { return std::chrono::duration<double, std::milli>(Clock::now() - t.wall).count(); }
static double cpu_ms(const Timer& t) { return cpu_now() - t.cpu; }

static int convergence(const char* path) {
  testing::TestMesh mesh;
  if (!testing::read_ply(path, mesh)) {
    std::fprintf(stderr, "cannot read %s\n", path);
    return 1;
  }
  float lo[3] = {1e30f, 1e30f, 1e30f}, hi[3] = {-1e30f, -1e30f, -1e30f};
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i)
    lo[i % 3] = std::min(lo[i % 3], mesh.vertices[i]), hi[i % 3] = std::max(hi[i % 3], mesh.vertices[i]);
  const float extent = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
  for (float& v : mesh.vertices) v *= 0.1f / extent;  // 10 cm on the longest axis
  const MeshView mv = mesh.view();
  Medium med;  // sigma_s' = 1000 /m, sigma_tr = 200 /m: a diffusion length of 5 mm, 1/20 of the object
  med.sigma_t = {1013.3f, 1013.3f, 1013.3f};
  med.albedo = {1000.f / 1013.3f, 1000.f / 1013.3f, 1000.f / 1013.3f};
  med.ior = 1.4f;
  const std::vector<Medium> media = {med};
  Light sun;
  sun.direction = glm::normalize(glm::dvec3(0.2, -0.3, -1.0));
  sun.strength = 10.0;
  const std::vector<Light> lights = {sun};
  const std::size_t nv = mesh.vertices.size() / 3;
  auto bake = [&](int res, double& ms) {
    VoxelizeParams vp;
    vp.resolution = res;
    const SolidGrid grid = voxelize(mv, vp);
    std::vector<std::uint8_t> mask(grid.spec.count());
    for (std::size_t v = 0; v < mask.size(); ++v) mask[v] = grid.solid[v] | grid.surface[v];
    DiffusionStageInput in;
    in.mesh = &mv;
    in.lights = &lights;
    in.media = &media;
    in.spec = grid.spec;
    in.mask = mask.data();
    in.channels = 1;
    DiffusionParams p;
    p.threads = 1;
    p.tolerance = 1e-5;
    p.max_iterations = 100;
    std::vector<float> phi(grid.spec.count(), 0.f), L(grid.spec.count()), out(nv);
    Timer t;
    const DiffusionStats st = diffusion_stage(in, p, nullptr, phi.data(), false, L.data());
    ms = cpu_ms(t);
    sample_points(grid.spec, 1, L.data(), mask.data(), mesh.vertices.data(), nv, out.data());
    std::printf("  %3d: %dx%dx%d, %d iterations, %.0f ms thread-cpu\n", res, grid.spec.dims.x, grid.spec.dims.y,
                grid.spec.dims.z, st.iterations, ms);
    return out;
  };
  double ms = 0;
  std::printf("diffusion self-convergence on %s (%zu vertices):\n", path, nv);
  const std::vector<float> ref = bake(192, ms);
  double sum_ref = 0;
  for (float x : ref) sum_ref += x;
  for (int res : {32, 48, 64, 96, 128}) {
    const std::vector<float> L = bake(res, ms);
    double err = 0;
    for (std::size_t i = 0; i < nv; ++i) err += std::abs(double(L[i]) - ref[i]);
    std::printf("  rel-L1 at %3d against 192: %.4f\n", res, err / sum_ref);
  }
  return 0;
}

int main(int argc, char** argv) {
  if (argc > 2 && std::string(argv[1]) == "--convergence") return convergence(argv[2]);
  const int n = argc > 1 ? std::atoi(argv[1]) : 64;
  const int threads = argc > 2 ? std::atoi(argv[2]) : 1;
  const int repeats = argc > 3 ? std::atoi(argv[3]) : 5;
  const int sweeps = argc > 4 ? std::atoi(argv[4]) : DiffusionParams().sweeps;
  const double tolerance = argc > 5 ? std::atof(argv[5]) : DiffusionParams().tolerance;
  const int C = 3;
  GridSpec spec;
  spec.dims = {n, n, n};
  spec.voxel_size = 0.05 / n;  // a 5 cm object
  const std::size_t count = spec.count();
  std::vector<std::uint8_t> mask(count, 0);
  std::vector<float> sa(count * C, 0.f), ss(count * C, 0.f);
  const glm::dvec3 centre(0.025);
  const double R = 0.025 - spec.voxel_size;
  std::size_t medium = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        const glm::dvec3 p = spec.centre(i, j, k);
        if (glm::length(p - centre) > R) continue;
        const std::size_t v = spec.index(i, j, k);
        mask[v] = 1;
        ++medium;
        // Skin-like (Blender radius about (1, 0.2, 0.1) cm): sigma_t' = 1000 /m, albedo by channel,
        // with a denser core.
        const double core = glm::length(p - centre) < 0.5 * R ? 2.0 : 1.0;
        const double alb[3] = {0.999, 0.99, 0.97};
        for (int c = 0; c < C; ++c) {
          sa[v * C + c] = float(core * 1000 * (1 - alb[c]));
          ss[v * C + c] = float(core * 1000 * alb[c]);
        }
      }
  DiffusionMedium m;
  m.spec = spec;
  m.channels = C;
  m.mask = mask.data();
  m.sigma_a = sa.data();
  m.sigma_s = ss.data();
  m.eta_uniform = 1.4;
  // Sun texels (pitch h/2) on the upper hemisphere, as render_rsm would give for light along -z.
  std::vector<RsmTexel> texels;
  const double pitch = 0.5 * spec.voxel_size, E = 1000;
  for (double x = -R; x <= R; x += pitch)
    for (double y = -R; y <= R; y += pitch) {
      const double r2 = x * x + y * y;
      if (r2 >= R * R) continue;
      const glm::dvec3 pos = centre + glm::dvec3(x, y, std::sqrt(R * R - r2));
      RsmTexel t;
      t.position = glm::vec3(pos);
      t.normal = glm::vec3(glm::normalize(pos - centre));
      t.cos_theta = t.normal.z;
      t.flux = glm::vec3(float(E * pitch * pitch));
      t.triangle = -1;
      texels.push_back(t);
    }
  DiffusionParams p;
  p.threads = threads;
  p.tolerance = tolerance;
  p.sweeps = sweeps;
  // best (wall, cpu) per stage over the repeats
  enum { kSources, kOperator, kCold, kWarm, kRadiance, kStages };
  const char* names[kStages] = {"sources", "operator+hierarchy (3 ch.)", "first frame solve", "next frame solve",
                                "radiance"};
  double wall[kStages], cpu[kStages];
  std::fill(wall, wall + kStages, 1e30);
  std::fill(cpu, cpu + kStages, 1e30);
  auto record = [&](int stage, const Timer& t) {
    wall[stage] = std::min(wall[stage], ms(t));
    cpu[stage] = std::min(cpu[stage], cpu_ms(t));
  };
  DiffusionStats cold_stats, warm_stats;
  std::vector<mg::Level> levels(1);
  std::vector<float> q(count * C, 0.f), phi(count * C, 0.f), L(count * C), q2(count * C);
  DiffusionSolver solver;                           // kept between frames, as the live preview keeps it
  solver.solve(m, q.data(), phi.data(), false, p);  // (q is still 0 here: this only builds the levels)
  for (int rep = 0; rep < repeats; ++rep) {
    Timer t;
    std::fill(q.begin(), q.end(), 0.f);
    diffusion_sources(texels, m, nullptr, 0, q.data());
    record(kSources, t);
    t = Timer();
    for (int c = 0; c < C; ++c) {
      diffusion_operator(m, c, levels[0]);
      mg::build_hierarchy(levels);
    }
    record(kOperator, t);
    t = Timer();
    DiffusionSolver first;  // the first frame: a new solver, from zero
    cold_stats = first.solve(m, q.data(), phi.data(), false, p);
    record(kCold, t);
    for (std::size_t i = 0; i < q.size(); ++i) q2[i] = 1.03f * q[i];
    t = Timer();
    warm_stats = solver.solve(m, q2.data(), phi.data(), true, p);
    record(kWarm, t);
    t = Timer();
    diffusion_radiance(m, phi.data(), L.data());
    record(kRadiance, t);
  }
  std::printf(
      "diffusion %d^3 (%zu medium voxels, %zu texels), 3 channels, threads %d, sweeps %d, tolerance %.0e, best of "
      "%d:\n",
      n, medium, texels.size(), threads, sweeps, tolerance, repeats);
  for (int st = 0; st < kStages; ++st) {
    std::printf("  %-28s wall %7.1f ms  thread-cpu %7.1f ms", names[st], wall[st], cpu[st]);
    if (st == kCold) std::printf("  (%d iterations, residual %.1e)", cold_stats.iterations, cold_stats.residual);
    if (st == kWarm) std::printf("  (%d iterations, residual %.1e)", warm_stats.iterations, warm_stats.residual);
    std::printf("\n");
  }
  {  // What the tolerance costs in the image: both frames' radiance against a 1e-7 solve of the same sources.
    DiffusionParams tight = p;
    tight.tolerance = 1e-7;
    tight.max_iterations = 200;
    std::vector<float> phi_ref(count * C, 0.f), L_ref(count * C), phi_cold(count * C, 0.f), L_cold(count * C);
    DiffusionSolver().solve(m, q2.data(), phi_ref.data(), false, tight);
    diffusion_radiance(m, phi_ref.data(), L_ref.data());
    DiffusionSolver().solve(m, q2.data(), phi_cold.data(), false, p);
    diffusion_radiance(m, phi_cold.data(), L_cold.data());
    auto report = [&](const char* what, const std::vector<float>& x) {
      double num = 0, den = 0, worst = 0, peak = 0;
      for (std::size_t i = 0; i < x.size(); ++i) {
        num += std::abs(double(x[i]) - L_ref[i]);
        den += L_ref[i];
        worst = std::max(worst, std::abs(double(x[i]) - L_ref[i]));
        peak = std::max(peak, double(L_ref[i]));
      }
      std::printf("  %-28s radiance vs a 1e-7 solve: rel-L1 %.1e, max |dL| / max L %.1e\n", what, num / den,
                  worst / peak);
    };
    report("first frame", L_cold);
    report("next frame (warm)", L);
  }
  if (std::getenv("LUCENT_BENCH_GPU")) {  // the same first-frame solve on the GPU backend (llvmpipe here)
    std::vector<float> g(count * C, 0.f);
    double best = 1e30;
    DiffusionStats gs;
    for (int rep = 0; rep < repeats; ++rep) {
      Timer t;
      gs = gpu::solve_diffusion(m, q.data(), g.data(), false, p);
      best = std::min(best, ms(t));
    }
    std::printf("  gpu first frame solve        wall %7.1f ms  (%d v-cycles, residual %.1e; %s)\n", best, gs.iterations,
                gs.residual, gpu::device_info().c_str());
  }
  return 0;
}
