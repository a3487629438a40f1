// Small meshes for the C++ tests: built analytically, or the real meshes of tests/data/meshes
// (unpacked into the build tree by CMake: LUCENT_MESH_DIR).
#pragma once

#include <cmath>
#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "lucent/mesh.h"
#include "lucent/voxelize.h"

namespace lucent::testing {

// The medium voxels of a voxelized mesh (solid | surface), one flag per voxel: what the bake's
// stages take as their mask.
inline std::vector<std::uint8_t> medium_mask(const SolidGrid& g) {
  std::vector<std::uint8_t> m(g.spec.count());
  for (std::size_t v = 0; v < m.size(); ++v) m[v] = g.solid[v] | g.surface[v];
  return m;
}

struct TestMesh {
  std::vector<float> vertices;          // V by 3
  std::vector<std::int32_t> triangles;  // T by 3
  MeshView view() const {
    MeshView m;
    m.vertices = vertices.data();
    m.num_vertices = static_cast<std::int64_t>(vertices.size() / 3);
    m.triangles = triangles.data();
    m.num_triangles = static_cast<std::int64_t>(triangles.size() / 3);
    return m;
  }
};

// Axis-aligned box [lo, hi], 12 outward-facing triangles; drop_top removes the two +z triangles.
inline TestMesh box_mesh(const float lo[3], const float hi[3], bool drop_top = false) {
  TestMesh m;
  for (int c = 0; c < 8; ++c) {
    m.vertices.push_back(c & 1 ? hi[0] : lo[0]);
    m.vertices.push_back(c & 2 ? hi[1] : lo[1]);
    m.vertices.push_back(c & 4 ? hi[2] : lo[2]);
  }
  const int faces[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                            {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (int f = 0; f < 12; ++f) {
    if (drop_top && (f == 2 || f == 3)) continue;
    for (int k = 0; k < 3; ++k) m.triangles.push_back(faces[f][k]);
  }
  return m;
}

inline TestMesh box_mesh(const glm::dvec3& lo, const glm::dvec3& hi) {
  const float l[3] = {float(lo.x), float(lo.y), float(lo.z)}, h[3] = {float(hi.x), float(hi.y), float(hi.z)};
  return box_mesh(l, h);
}

// UV sphere of radius r centred at the origin, poles on the z axis, outward-facing.
inline TestMesh uv_sphere(double r, int segments = 96, int rings = 48) {
  TestMesh m;
  const double pi = 3.14159265358979323846;
  auto add = [&](double x, double y, double z) {
    m.vertices.push_back(static_cast<float>(x));
    m.vertices.push_back(static_cast<float>(y));
    m.vertices.push_back(static_cast<float>(z));
  };
  add(0, 0, r);
  for (int i = 1; i < rings; ++i) {
    double th = pi * i / rings;
    for (int j = 0; j < segments; ++j) {
      double ph = 2 * pi * j / segments;
      add(r * std::sin(th) * std::cos(ph), r * std::sin(th) * std::sin(ph), r * std::cos(th));
    }
  }
  add(0, 0, -r);
  auto tri = [&](int a, int b, int c) {
    m.triangles.push_back(a);
    m.triangles.push_back(b);
    m.triangles.push_back(c);
  };
  for (int j = 0; j < segments; ++j) tri(0, 1 + j, 1 + (j + 1) % segments);
  for (int i = 0; i < rings - 2; ++i)
    for (int j = 0; j < segments; ++j) {
      int a = 1 + i * segments + j, b = 1 + i * segments + (j + 1) % segments, c = a + segments, d = b + segments;
      tri(a, c, b);
      tri(b, c, d);
    }
  int last = static_cast<int>(m.vertices.size() / 3) - 1, base = 1 + (rings - 2) * segments;
  for (int j = 0; j < segments; ++j) tri(base + j, last, base + (j + 1) % segments);
  return m;
}

// Exact volume enclosed by a closed, consistently oriented mesh (divergence theorem).
inline double enclosed_volume(const TestMesh& m) {
  double v = 0;
  for (std::size_t t = 0; t < m.triangles.size(); t += 3) {
    const float* a = &m.vertices[3 * m.triangles[t]];
    const float* b = &m.vertices[3 * m.triangles[t + 1]];
    const float* c = &m.vertices[3 * m.triangles[t + 2]];
    v += (double(a[0]) * (double(b[1]) * c[2] - double(b[2]) * c[1]) -
          double(a[1]) * (double(b[0]) * c[2] - double(b[2]) * c[0]) +
          double(a[2]) * (double(b[0]) * c[1] - double(b[1]) * c[0])) /
         6.0;
  }
  return std::abs(v);
}

// Binary little-endian PLY as in tests/data/meshes (float xyz; uchar count + int indices).
inline bool read_ply(const std::string& path, TestMesh& m) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return false;
  std::string line;
  long nv = 0, nf = 0;
  while (std::getline(f, line)) {
    if (line.rfind("element vertex", 0) == 0) nv = std::stol(line.substr(15));
    if (line.rfind("element face", 0) == 0) nf = std::stol(line.substr(13));
    if (line == "end_header") break;
  }
  m.vertices.resize(3 * nv);
  f.read(reinterpret_cast<char*>(m.vertices.data()), 12 * nv);
  m.triangles.resize(3 * nf);
  for (long i = 0; i < nf; ++i) {
    unsigned char n = 0;
    f.read(reinterpret_cast<char*>(&n), 1);
    if (n != 3) return false;
    f.read(reinterpret_cast<char*>(&m.triangles[3 * i]), 12);
  }
  return static_cast<bool>(f);
}

inline std::string mesh_path(const std::string& name) { return std::string(LUCENT_MESH_DIR) + "/" + name; }

}  // namespace lucent::testing
