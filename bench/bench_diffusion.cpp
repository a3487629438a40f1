// Time per diffusion solve (diffusion.h) at 64^3 on this machine: a sphere of heterogeneous
// skin-like medium (red scatters far, blue little) filling the grid, lit from above by sun texels,
// three channels, the solver's default tolerance (1e-4) unless given. Reports the first frame (a new
// DiffusionSolver, phi from zero: operator, hierarchy and fresh scratch included), the next
// live-preview frame (the same solver, the light 3% brighter, the previous phi as the start; the
// medium is unchanged so the operator is reused), and the stages around them. Built as lucent_bench_diffusion; run from
// the build tree:
//   build/native/lucent_bench_diffusion [resolution] [threads] [repeats] [sweeps] [tolerance]
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "lucent/diffusion.h"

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

int main(int argc, char** argv) {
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
  return 0;
}
