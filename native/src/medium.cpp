// Per-voxel media and extinction for the bake (see medium.h).
#include "lucent/medium.h"

#include <omp.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <string>

#include "lucent/errors.h"

namespace lucent {

namespace {
constexpr double kLum[3] = {0.2126, 0.7152, 0.0722};
constexpr std::uint64_t kNone = ~std::uint64_t(0);

inline void atomic_min(std::uint64_t* slot, std::uint64_t key) {
  std::uint64_t cur = __atomic_load_n(slot, __ATOMIC_RELAXED);
  while (key < cur && !__atomic_compare_exchange_n(slot, &cur, key, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) {
  }
}
}  // namespace

void validate_medium(const Medium& m, std::size_t index) {
  const std::string who = "medium " + std::to_string(index) + ": ";
  for (int c = 0; c < 3; ++c) {
    if (!std::isfinite(m.sigma_t[c]) || m.sigma_t[c] < 0.f)
      throw InvalidArgument(who + "sigma_t must be finite and >= 0");
    if (!std::isfinite(m.albedo[c]) || m.albedo[c] < 0.f || m.albedo[c] > 1.f)
      throw InvalidArgument(who + "albedo must be in [0, 1]");
  }
  if (!std::isfinite(m.anisotropy) || m.anisotropy <= -1.f || m.anisotropy >= 1.f)
    throw InvalidArgument(who + "anisotropy must be in (-1, 1)");
  if (!std::isfinite(m.ior) || m.ior < 1.f || m.ior > 4.f) throw InvalidArgument(who + "ior must be in [1, 4]");
}

std::vector<std::int32_t> assign_media(const MeshView& mesh, const std::int32_t* triangle_media, int num_media,
                                       const GridSpec& spec, const std::uint8_t* mask, Interrupter* interrupter) {
  const std::size_t count = spec.count();
  std::vector<std::int32_t> id(count, -1);
  if (!triangle_media || num_media <= 1) {
    for (std::size_t v = 0; v < count; ++v)
      if (mask[v]) id[v] = 0;
    return id;
  }
  // 1. Surface voxels: the nearest triangle through each, as an atomic minimum of
  //    (float bits of the plane distance) << 32 | triangle, a total order (deterministic).
  std::vector<std::uint64_t> best(count, kNone);
  const double h = spec.voxel_size;
  RegionGuard guard(interrupter);
#pragma omp parallel for schedule(dynamic, 256) if (mesh.num_triangles > 4096)
  for (std::int64_t f = 0; f < mesh.num_triangles; ++f) {
    guard.run([&] {
      const std::int32_t* t = mesh.triangles + 3 * f;
      glm::dvec3 a = mesh.vertex(t[0]), b = mesh.vertex(t[1]), c = mesh.vertex(t[2]);
      glm::dvec3 n = glm::cross(b - a, c - a);
      double len = glm::length(n);
      if (!(len > 0)) return;
      n /= len;
      double edge = std::max({glm::length(b - a), glm::length(c - b), glm::length(a - c)});
      int s = static_cast<int>(std::min(4096.0, std::ceil(edge / (0.5 * h))));
      s = std::max(s, 1);
      for (int i = 0; i <= s; ++i)
        for (int j = 0; i + j <= s; ++j) {
          glm::dvec3 p = a + (b - a) * (double(i) / s) + (c - a) * (double(j) / s);
          glm::dvec3 g = glm::floor((p - spec.origin) / h);
          if (g.x < 0 || g.y < 0 || g.z < 0 || g.x >= spec.dims.x || g.y >= spec.dims.y || g.z >= spec.dims.z) continue;
          std::size_t v = spec.index(int(g.x), int(g.y), int(g.z));
          if (!mask[v]) continue;
          float dist = static_cast<float>(std::fabs(glm::dot(spec.centre(int(g.x), int(g.y), int(g.z)) - a, n)));
          std::uint32_t bits;
          std::memcpy(&bits, &dist, sizeof bits);
          atomic_min(&best[v], (std::uint64_t(bits) << 32) | std::uint64_t(f));
        }
    });
  }
  guard.rethrow();
  // 2. Breadth-first search inward, serial and in index order (deterministic).
  std::vector<std::size_t> queue;
  queue.reserve(count / 4 + 16);
  for (std::size_t v = 0; v < count; ++v)
    if (best[v] != kNone) {
      id[v] = triangle_media[best[v] & 0xffffffffu];
      queue.push_back(v);
    }
  const std::size_t sy = spec.dims.z, sx = std::size_t(spec.dims.y) * spec.dims.z;
  for (std::size_t head = 0; head < queue.size(); ++head) {
    std::size_t v = queue[head];
    int i = int(v / sx), j = int((v / sy) % spec.dims.y), k = int(v % sy);
    const int off[6][3] = {{-1, 0, 0}, {1, 0, 0}, {0, -1, 0}, {0, 1, 0}, {0, 0, -1}, {0, 0, 1}};
    for (auto& o : off) {
      int a = i + o[0], b = j + o[1], c = k + o[2];
      if (!spec.contains(a, b, c)) continue;
      std::size_t u = spec.index(a, b, c);
      if (!mask[u] || id[u] >= 0) continue;
      id[u] = id[v];
      queue.push_back(u);
    }
  }
  for (std::size_t v = 0; v < count; ++v)
    if (mask[v] && id[v] < 0) id[v] = 0;
  return id;
}

void build_sigma(const std::vector<Medium>& media, const std::int32_t* voxel_media, const DensityField* density,
                 const GridSpec& spec, const std::uint8_t* mask, int channels, float* sigma) {
  if (media.empty()) throw InvalidArgument("build_sigma: no media");
  if (channels != 1 && channels != 3) throw InvalidArgument("build_sigma: channels must be 1 or 3");
  const std::int64_t count = static_cast<std::int64_t>(spec.count());
  if (density &&
      (density->spec.dims != spec.dims || (density->channels != 1 && density->channels != 3) || !density->data))
    throw InvalidArgument("build_sigma: the density must be 1 or 3 channels on the bake grid");
  // Serial up to 2^21 voxels (about a millisecond): a two-thread region costs up to milliseconds
  // when another process holds the second core (issue 16).
  constexpr std::int64_t kParallelVoxels = std::int64_t(1) << 21;
#pragma omp parallel for schedule(static) if (count > kParallelVoxels)
  for (std::int64_t v = 0; v < count; ++v) {
    float* s = sigma + v * channels;
    if (!mask[v]) {
      for (int c = 0; c < channels; ++c) s[c] = 0.f;
      continue;
    }
    int m = voxel_media && voxel_media[v] >= 0 ? voxel_media[v] : 0;
    double rgb[3];
    for (int c = 0; c < 3; ++c) rgb[c] = media[m].sigma_t[c];
    if (density) {
      const float* d = density->data + v * density->channels;
      for (int c = 0; c < 3; ++c) rgb[c] *= d[density->channels == 1 ? 0 : c];
    }
    for (double& x : rgb) x = std::min(x, double(FLT_MAX));  // finite for the solver
    if (channels == 1)
      s[0] = static_cast<float>(
          rgb[0] == rgb[1] && rgb[0] == rgb[2] ? rgb[0] : kLum[0] * rgb[0] + kLum[1] * rgb[1] + kLum[2] * rgb[2]);
    else
      for (int c = 0; c < 3; ++c) s[c] = static_cast<float>(rgb[c]);
  }
}

}  // namespace lucent
