// Cost of K sun shadow maps (issue 14: a world sampled into K suns), separate against batched, on the
// CPU core: K calls of render_rsm against one render_rsm_batch (rsm_batch.h), the same texels. Built as
// lucent_bench_rsm_batch; bench/bench_world.py runs it. Prints one line per K:
//   K separate_ms batched_ms texels texels sep_cpu_ms bat_cpu_ms sep_min_ms bat_min_ms
// (per frame = all K maps; wall medians over the repeats, the process's CPU time medians (all its
// threads: robust to being descheduled on a shared machine), wall minima; separate and batched
// alternate which goes first from repeat to repeat)
//   build/native/lucent_bench_rsm_batch [mesh.ply|sphere] [resolution] [factor] [repeats] [threads] [K...]
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "lucent/rsm_batch.h"
#include "lucent/voxelize.h"
#include "voxel_test_meshes.h"

using namespace lucent;
using namespace lucent::testing;

namespace {

double cpu_ms() {
  timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return 1e3 * double(t.tv_sec) + 1e-6 * double(t.tv_nsec);
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// K suns from a spiral over the sphere of directions (a median cut's directions are as spread).
std::vector<Light> suns(int k) {
  std::vector<Light> ls;
  for (int i = 0; i < k; ++i) {
    double z = 1 - (2 * i + 1.0) / k, phi = i * 2.39996322972865332, s = std::sqrt(1 - z * z);
    Light l;
    l.direction = -glm::dvec3(s * std::cos(phi), s * std::sin(phi), z);
    l.strength = 4 * M_PI / k;
    ls.push_back(l);
  }
  return ls;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string name = argc > 1 ? argv[1] : "bunny.ply";
  const int res = argc > 2 ? std::atoi(argv[2]) : 64, factor = argc > 3 ? std::atoi(argv[3]) : 2;
  const int repeats = argc > 4 ? std::atoi(argv[4]) : 5, threads = argc > 5 ? std::atoi(argv[5]) : 0;
  std::vector<int> ks;
  for (int i = 6; i < argc; ++i) ks.push_back(std::atoi(argv[i]));
  if (ks.empty()) ks = {8, 32, 128};
  TestMesh m;
  if (name == "sphere") {
    m = uv_sphere(0.05, 96, 48);
  } else if (!read_ply(mesh_path(name), m)) {
    std::fprintf(stderr, "cannot read %s\n", mesh_path(name).c_str());
    return 1;
  }
  MeshView mesh = m.view();
  validate_mesh(mesh);
  VoxelizeParams vp;
  vp.resolution = res;
  const GridSpec spec = fit_grid(mesh, vp);
  RsmParams p;
  p.factor = factor;
  p.threads = threads;
  std::printf("mesh %s vertices %lld triangles %lld grid %dx%dx%d factor %d threads %d\n", name.c_str(),
              (long long)mesh.num_vertices, (long long)mesh.num_triangles, spec.dims.x, spec.dims.y, spec.dims.z,
              factor, threads);
  using Clock = std::chrono::steady_clock;
  for (int k : ks) {
    const std::vector<Light> lights = suns(k);
    std::vector<double> sep, bat, sep_cpu, bat_cpu;
    std::size_t texels_sep = 0, texels_bat = 0;
    for (int r = 0; r < repeats; ++r) {
      // Alternate which goes first, so that neither always meets the heap and caches the other left.
      for (int pass = 0; pass < 2; ++pass) {
        const bool batched = (pass == 1) != (r % 2 == 1);
        const double c0 = cpu_ms();
        const auto t0 = Clock::now();
        std::size_t n = 0;
        if (batched)
          render_rsm_batch(mesh, lights, spec, p, [&](std::size_t, std::vector<RsmTexel>& t) { n += t.size(); });
        else
          for (const Light& l : lights) n += render_rsm(mesh, l, spec, p).size();
        const double wall = std::chrono::duration<double, std::milli>(Clock::now() - t0).count(), cpu = cpu_ms() - c0;
        (batched ? bat : sep).push_back(wall);
        (batched ? bat_cpu : sep_cpu).push_back(cpu);
        (batched ? texels_bat : texels_sep) = n;
      }
    }
    std::printf("K %d separate_ms %.3f batched_ms %.3f texels %zu %zu %.3f %.3f %.3f %.3f\n", k, median(sep), median(bat),
                texels_sep, texels_bat, median(sep_cpu), median(bat_cpu), *std::min_element(sep.begin(), sep.end()),
                *std::min_element(bat.begin(), bat.end()));
    std::fflush(stdout);
  }
  return 0;
}
