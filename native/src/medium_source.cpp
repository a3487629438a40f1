// The engine's evaluation of a medium source on the bake grid (see medium_source.h). The semantics
// are those addon/media.py had (density_for): tests/python/test_media.py checks each source kind
// against that computation done with the standalone functions.
#include "lucent/medium_source.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "lucent/errors.h"
#include "lucent/material_coords.h"
#include "lucent/surface_field.h"
#include "lucent/voxelize.h"

namespace lucent {

namespace {

void check_field(const AffineGrid& g, const char* kind) {
  const std::string who = std::string("medium source ") + kind + ": ";
  if (g.channels != 1 && g.channels != 3) throw InvalidArgument(who + "data must have 1 or 3 channels");
  try {
    validate_affine_grid(g);
  } catch (const InvalidArgument& e) {
    throw InvalidArgument(who + e.what());
  }
  // Negative values are legal (clamped to 0 after sampling, as a VDB's may be); NaN and Inf are not.
  const std::size_t n = std::size_t(g.dims.x) * g.dims.y * g.dims.z * g.channels;
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(g.data[i]))
      throw InvalidArgument(who + "density value " + std::to_string(i) + " is NaN or infinite");
}

void check_finite(const float* x, std::size_t n, const char* what) {
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(x[i]))
      throw InvalidArgument(std::string(what) + " value " + std::to_string(i) + " is NaN or infinite");
}

}  // namespace

void validate_medium_source(const MeshView& mesh, const MediumSource& s) {
  if (!std::isfinite(s.strength) || s.strength < 0.f)
    throw InvalidArgument("medium source: strength must be finite and >= 0");
  switch (s.kind) {
    case MediumSourceKind::None: break;
    case MediumSourceKind::WorldGrid: check_field(s.field, "WORLD_GRID"); break;
    case MediumSourceKind::RestField:
      check_field(s.field, "REST_FIELD");
      if (!s.rest_vertices) throw InvalidArgument("medium source REST_FIELD needs rest_vertices");
      check_finite(s.rest_vertices, std::size_t(mesh.num_vertices) * 3, "rest_vertices");
      break;
    case MediumSourceKind::VertexField:
      if (!s.vertex_values) throw InvalidArgument("medium source VERTEX_FIELD needs values");
      if (s.vertex_channels != 1 && s.vertex_channels != 3)
        throw InvalidArgument("medium source VERTEX_FIELD: values must have 1 or 3 channels");
      break;  // carry_vertex_field names a NaN or infinite value's vertex
  }
  if (s.kind == MediumSourceKind::WorldGrid || s.kind == MediumSourceKind::RestField)
    if (std::isnan(s.background)) throw InvalidArgument("medium source: background must not be NaN");
  for (std::size_t i = 0; i < s.inclusions.size(); ++i) {
    const Inclusion& inc = s.inclusions[i];
    const std::string who = "inclusion " + std::to_string(i) + ": ";
    if (inc.mesh.num_triangles == 0) throw InvalidArgument(who + "the mesh has no faces");
    for (float r : inc.ratio)
      if (!std::isfinite(r) || r < 0.f) throw InvalidArgument(who + "ratio must be finite and >= 0");
    try {
      validate_mesh(inc.mesh);
    } catch (const InvalidArgument& e) {
      throw InvalidArgument(who + e.what());
    }
  }
}

int density_channels(const MediumSource& s) {
  if (!s.inclusions.empty()) return 3;
  switch (s.kind) {
    case MediumSourceKind::WorldGrid:
    case MediumSourceKind::RestField: return s.field.channels;
    case MediumSourceKind::VertexField: return s.vertex_channels;
    default: return 1;
  }
}

std::vector<float> evaluate_density(const MeshView& mesh, const MediumSource& s, const GridSpec& spec,
                                    const std::uint8_t* mask, Interrupter* interrupter) {
  const std::size_t count = spec.count();
  const int C = density_channels(s);
  // 1. The source's value per voxel, at C channels (a one-channel source widened for inclusions).
  std::vector<float> src;  // count * Cs
  int Cs = 1;
  if (s.kind == MediumSourceKind::WorldGrid || s.kind == MediumSourceKind::RestField) {
    Cs = s.field.channels;
    std::vector<std::size_t> voxels;
    for (std::size_t v = 0; v < count; ++v)
      if (mask[v]) voxels.push_back(v);
    std::vector<float> pts(voxels.size() * 3);
    if (s.kind == MediumSourceKind::WorldGrid) {
      // Voxel centres as float32 points (what sample_grid received from the add-on).
      const std::size_t sy = spec.dims.z, sx = std::size_t(spec.dims.y) * spec.dims.z;
      for (std::size_t q = 0; q < voxels.size(); ++q) {
        const std::size_t v = voxels[q];
        glm::dvec3 c = spec.centre(int(v / sx), int((v / sy) % spec.dims.y), int(v % sy));
        for (int a = 0; a < 3; ++a) pts[3 * q + a] = static_cast<float>(c[a]);
      }
    } else {
      SurfaceMap map = map_to_surface(mesh, spec, mask, interrupter);
      std::vector<float> coords = material_coords(mesh, s.rest_vertices, map, spec);
      for (std::size_t q = 0; q < voxels.size(); ++q)
        for (int a = 0; a < 3; ++a) pts[3 * q + a] = coords[3 * voxels[q] + a];
    }
    check_interrupt(interrupter, 0.25);
    std::vector<float> vals(voxels.size() * Cs);
    sample_affine_grid(s.field, pts.data(), voxels.size(), s.background, vals.data());
    src.assign(count * Cs, 1.f);
    for (std::size_t q = 0; q < voxels.size(); ++q)
      for (int c = 0; c < Cs; ++c) src[voxels[q] * Cs + c] = vals[q * Cs + c];
  } else if (s.kind == MediumSourceKind::VertexField) {
    Cs = s.vertex_channels;
    SurfaceMap map = map_to_surface(mesh, spec, mask, interrupter);
    src = carry_vertex_field(mesh, map, spec, s.vertex_values, Cs, 1.f);
  } else {
    src.assign(count, 1.f);
  }
  // 2. Clamp and scale (float, as numpy did: np.maximum(dens, 0) * np.float32(strength)).
  std::vector<float> dens(count * C);
  for (std::size_t v = 0; v < count; ++v)
    for (int c = 0; c < C; ++c) dens[v * C + c] = std::max(src[v * Cs + (Cs == 1 ? 0 : c)], 0.f) * s.strength;
  std::vector<float>().swap(src);
  // 3. Inclusions: another material inside each closed mesh.
  for (std::size_t i = 0; i < s.inclusions.size(); ++i) {
    const Inclusion& inc = s.inclusions[i];
    SolidGrid g = voxelize_on(inc.mesh, spec, InsideTest::Auto, interrupter);
    if (!g.closed)
      throw InvalidArgument("inclusion " + std::to_string(i) +
                            ": the mesh is not closed (some edge is not shared by exactly two triangles); an "
                            "inclusion must be a closed mesh, so that its inside is defined");
    for (std::size_t v = 0; v < count; ++v)
      if (g.solid[v] && mask[v])
        for (int c = 0; c < 3; ++c) dens[v * 3 + c] = inc.ratio[c];
  }
  return dens;
}

MediumSource world_grid_source(const DensityField& d) {
  MediumSource s;
  s.kind = MediumSourceKind::WorldGrid;
  s.field.dims = d.spec.dims;
  s.field.channels = d.channels;
  s.field.data = d.data;
  glm::dmat4 m(d.spec.voxel_size);
  m[3] = glm::dvec4(d.spec.origin + 0.5 * d.spec.voxel_size, 1.0);
  s.field.index_to_world = m;
  s.background = 1.f;
  return s;
}

}  // namespace lucent
