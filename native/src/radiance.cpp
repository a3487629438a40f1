// Seeding (Eqs. 2-3), emitted radiance (Eq. 1) and surface sampling, after Ozawa et al. 2016.
#include "lucent/radiance.h"

#include <omp.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <limits>
#include <string>

#include "lucent/errors.h"
#include "lucent/fresnel.h"
#include "lucent/resources.h"

namespace lucent {

namespace {

// Rec. 709 luminance, for the one-channel mode.
constexpr double kLum[3] = {0.2126, 0.7152, 0.0722};

bool find_voxel(const GridSpec& spec, const glm::dvec3& p, int& i, int& j, int& k) {
  glm::dvec3 g = (p - spec.origin) / spec.voxel_size;
  if (!(std::isfinite(g.x) && std::isfinite(g.y) && std::isfinite(g.z))) return false;
  glm::dvec3 f = glm::floor(g);
  if (f.x < 0 || f.y < 0 || f.z < 0 || f.x >= spec.dims.x || f.y >= spec.dims.y || f.z >= spec.dims.z) return false;
  i = int(f.x);
  j = int(f.y);
  k = int(f.z);
  return true;
}

void check_spec(const GridSpec& spec, const char* who) {
  if (!(spec.voxel_size > 0) || !std::isfinite(spec.voxel_size) || spec.dims.x < 1 || spec.dims.y < 1 ||
      spec.dims.z < 1)
    throw InvalidArgument(std::string(who) + ": the grid needs voxel_size > 0 and dims >= 1");
  validate_grid_spec(spec, who);  // NaN/Inf origins made every index conversion undefined (issue 17)
}

}  // namespace

void collect_irradiance(const std::vector<RsmTexel>& texels, const GridSpec& spec, const std::uint8_t* solid,
                        int rsm_factor, double eta, const float* triangle_eta, std::size_t num_triangles, int channels,
                        std::vector<IrradianceEntry>& out) {
  check_spec(spec, "inject_seeds");
  if (rsm_factor < 1) throw InvalidArgument("inject_seeds: rsm_factor must be >= 1");
  if (channels != 1 && channels != 3) throw InvalidArgument("inject_seeds: channels must be 1 or 3");
  if (!std::isfinite(eta) || eta < 1.0) throw InvalidArgument("inject_seeds: eta must be finite and >= 1");
  if (!solid) throw InvalidArgument("inject_seeds: null mask");
  // Eq. 3: P = (1/N^2) sum_i A_i with A_i = flux_i / (voxel_size/N)^2, so (1/N^2) A_i is
  // flux_i / voxel_size^2 whatever the texel's true footprint: P is an irradiance (W/m^2) that does
  // not depend on N. Ft(eta, cos_i) sits inside the sum, per texel (docs/model.md says why).
  const double pitch = spec.voxel_size / rsm_factor;
  const double scale = 1.0 / (pitch * pitch) / (double(rsm_factor) * rsm_factor);
  // Geometric growth: the bake calls this once per light into one vector, and an exact reserve per
  // call copied all earlier lights' entries each time (K suns of a world: 128 lights took 2.8-6.2 s
  // in this memmove on the bunny at 64, issue 14).
  const std::size_t need = out.size() + texels.size() * channels;
  if (need > out.capacity()) out.reserve(std::max(need, 2 * out.capacity()));
  for (const RsmTexel& t : texels) {
    glm::dvec3 p(t.position), n(t.normal);
    int i, j, k;
    bool found = false;
    // The texel lies on the surface; if its voxel is outside the medium (the surface cut the voxel
    // but missed its centre and the voxelizer left it empty), walk inward along -normal in half-voxel
    // steps, at most two voxels.
    for (int s = 0; s <= 4 && !found; ++s) {
      glm::dvec3 q = p - n * (0.5 * s * spec.voxel_size);
      if (find_voxel(spec, q, i, j, k) && solid[spec.index(i, j, k)]) found = true;
    }
    if (!found) continue;
    double e = eta;
    if (triangle_eta && t.triangle >= 0 && static_cast<std::size_t>(t.triangle) < num_triangles)
      e = triangle_eta[t.triangle];
    double w = fresnel_transmittance(e, t.cos_theta) * scale;
    std::uint64_t v = spec.index(i, j, k);
    if (channels == 1) {
      // Luminance; a grey flux is taken as is (the weights sum to 1 only up to rounding).
      double f = t.flux.x == t.flux.y && t.flux.x == t.flux.z
                     ? double(t.flux.x)
                     : kLum[0] * t.flux.x + kLum[1] * t.flux.y + kLum[2] * t.flux.z;
      out.push_back({v, w * f});
    } else {
      out.push_back({3 * v + 0, w * t.flux.x});
      out.push_back({3 * v + 1, w * t.flux.y});
      out.push_back({3 * v + 2, w * t.flux.z});
    }
  }
}

void reduce_irradiance(std::vector<IrradianceEntry>& e) {
  std::stable_sort(e.begin(), e.end(),
                   [](const IrradianceEntry& a, const IrradianceEntry& b) { return a.index < b.index; });
  std::size_t w = 0;
  for (std::size_t r = 0; r < e.size(); ++r) {
    if (w > 0 && e[w - 1].index == e[r].index)
      e[w - 1].value += e[r].value;
    else
      e[w++] = e[r];
  }
  e.resize(w);
}

void seeds_from_irradiance(const std::vector<IrradianceEntry>& reduced, std::size_t n, float* seeds) {
  std::fill(seeds, seeds + n, std::numeric_limits<float>::infinity());
  for (const IrradianceEntry& x : reduced)
    if (x.index < n && x.value > 0.0) seeds[x.index] = static_cast<float>(-std::log(x.value));  // Eq. 2
}

void accumulate_irradiance(const std::vector<RsmTexel>& texels, const GridSpec& spec, const std::uint8_t* solid,
                           int rsm_factor, double eta, const float* triangle_eta, std::size_t num_triangles,
                           int channels, double* P) {
  if (!P) throw InvalidArgument("inject_seeds: null output");
  std::vector<IrradianceEntry> e;
  collect_irradiance(texels, spec, solid, rsm_factor, eta, triangle_eta, num_triangles, channels, e);
  for (const IrradianceEntry& x : e) P[x.index] += x.value;  // texel order: deterministic
}

void seeds_from_irradiance(const double* P, std::size_t n, float* seeds) {
  // Eq. 2: n0 = -ln(Ft P), with Ft already inside P. -ln of a double P in (0, DBL_MAX] stays in
  // [-709.8, 745], finite as a float; P == 0 (no light) is no source.
  const std::int64_t m = static_cast<std::int64_t>(n);
  // Parallel only past 2^21 values: serially this pass takes about a millisecond there, while a
  // two-thread region costs up to milliseconds when another process holds the second core (issue 16).
#pragma omp parallel for schedule(static) if (m > (1 << 21))
  for (std::int64_t v = 0; v < m; ++v)
    seeds[v] = P[v] > 0.0 ? static_cast<float>(-std::log(P[v])) : std::numeric_limits<float>::infinity();
}

void inject_seeds(const std::vector<RsmTexel>& texels, const GridSpec& spec, const std::uint8_t* solid, int rsm_factor,
                  double eta, int channels, float* seeds) {
  std::vector<IrradianceEntry> e;
  collect_irradiance(texels, spec, solid, rsm_factor, eta, nullptr, 0, channels, e);
  reduce_irradiance(e);
  seeds_from_irradiance(e, spec.count() * channels, seeds);
}

void emit_radiance(const float* paths, std::size_t n, double ft, float* radiance) {
  if (!std::isfinite(ft) || ft < 0.0) throw InvalidArgument("emit_radiance: ft must be finite and >= 0");
  const std::int64_t m = static_cast<std::int64_t>(n);
  // Serial up to 2^21 values (about 2 ms), as in seeds_from_irradiance.
#pragma omp parallel for schedule(static) if (m > (1 << 21))
  for (std::int64_t v = 0; v < m; ++v) {
    // Eq. 1: L = Ft exp(-n), evaluated in double. Past the float normal range (n > ~87 once Ft is in)
    // the value is flushed to exactly 0: a denormal would be flushed on llvmpipe and is slow on
    // CPUs. NaN (none should arrive) counts as no light. Very negative n (a huge light) saturates at
    // FLT_MAX instead of overflowing to inf.
    double p = paths[v];
    double L;
    if (std::isnan(p) || p > 745.0)
      L = 0.0;
    else if (p < -700.0)
      L = ft > 0 ? DBL_MAX : 0.0;
    else
      L = ft * std::exp(-p);
    if (L < static_cast<double>(FLT_MIN)) L = 0.0;
    radiance[v] = static_cast<float>(std::min(L, static_cast<double>(FLT_MAX)));
  }
}

void sample_points(const GridSpec& spec, int channels, const float* field, const std::uint8_t* valid,
                   const float* points, std::size_t num_points, float* out) {
  check_spec(spec, "sample_points");
  if (channels < 1) throw InvalidArgument("sample_points: channels must be >= 1");
  if (!field || !valid || (num_points && (!points || !out))) throw InvalidArgument("sample_points: null array");
  const std::int64_t m = static_cast<std::int64_t>(num_points);
  const double h = spec.voxel_size;
#pragma omp parallel for schedule(static) if (m > (1 << 14))
  for (std::int64_t q = 0; q < m; ++q) {
    float* o = out + q * channels;
    for (int c = 0; c < channels; ++c) o[c] = 0.f;
    glm::dvec3 p(points[3 * q], points[3 * q + 1], points[3 * q + 2]);
    if (!(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z))) continue;
    // Continuous voxel coordinate: voxel centres sit at integers (grid.h).
    glm::dvec3 g = (p - spec.origin) / h - 0.5;
    if (glm::any(glm::greaterThan(glm::abs(g), glm::dvec3(1e9)))) continue;
    glm::dvec3 f = glm::floor(g);
    glm::ivec3 b(f);
    glm::dvec3 t = g - f;
    double acc[16] = {0};
    double wsum = 0;
    double* a = channels <= 16 ? acc : nullptr;
    std::vector<double> big;
    if (!a) {
      big.assign(channels, 0.0);
      a = big.data();
    }
    for (int corner = 0; corner < 8; ++corner) {
      int i = b.x + (corner & 1), j = b.y + ((corner >> 1) & 1), k = b.z + ((corner >> 2) & 1);
      if (!spec.contains(i, j, k)) continue;
      std::size_t v = spec.index(i, j, k);
      if (!valid[v]) continue;
      double w = ((corner & 1) ? t.x : 1 - t.x) * (((corner >> 1) & 1) ? t.y : 1 - t.y) *
                 (((corner >> 2) & 1) ? t.z : 1 - t.z);
      if (w <= 0) continue;
      wsum += w;
      for (int c = 0; c < channels; ++c) a[c] += w * field[v * channels + c];
    }
    if (wsum > 1e-9) {
      // Renormalized over the valid corners: empty voxels outside never darken the surface.
      for (int c = 0; c < channels; ++c) o[c] = static_cast<float>(a[c] / wsum);
      continue;
    }
    // No valid corner: the nearest valid voxel centre within two voxels (ties: lowest index).
    glm::ivec3 n(glm::floor(g + 0.5));
    double best = 4.0 * h * h * (1 + 1e-9);
    std::int64_t pick = -1;
    for (int i = n.x - 2; i <= n.x + 2; ++i)
      for (int j = n.y - 2; j <= n.y + 2; ++j)
        for (int k = n.z - 2; k <= n.z + 2; ++k) {
          if (!spec.contains(i, j, k)) continue;
          std::size_t v = spec.index(i, j, k);
          if (!valid[v]) continue;
          glm::dvec3 d = spec.centre(i, j, k) - p;
          double d2 = glm::dot(d, d);
          if (d2 < best || (d2 == best && static_cast<std::int64_t>(v) < pick)) {
            best = d2;
            pick = static_cast<std::int64_t>(v);
          }
        }
    if (pick >= 0)
      for (int c = 0; c < channels; ++c) o[c] = field[pick * channels + c];
  }
}

}  // namespace lucent
