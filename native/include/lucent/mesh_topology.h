// Edge topology of a triangle mesh as indexed: no vertices are merged, so two triangles share an
// edge only when they use the same two vertex indices.
#pragma once

#include <cstdint>
#include <vector>

#include "lucent/mesh.h"

namespace lucent {

struct EdgeCounts {
  std::int64_t edges = 0;         // distinct undirected edges
  std::int64_t boundary = 0;      // edges used by exactly one triangle (holes)
  std::int64_t non_manifold = 0;  // edges used by three or more triangles
  std::int64_t odd = 0;           // edges used by an odd number of triangles (boundary ones included)
  bool closed() const { return edges > 0 && boundary == 0 && non_manifold == 0; }
  // Every edge used an even number of times: the mesh is a cycle mod 2, so the parity of the
  // crossings along a line is the same whichever way the line goes round an edge, and column
  // parity is exact even with non-manifold edges (the Stanford dragons: edges of 2, 4 and 6).
  bool even() const { return edges > 0 && odd == 0; }
};

// Counts the edges of a validated mesh (validate_mesh). Triangles that repeat a vertex index are
// degenerate and ignored; zero-area triangles with three distinct indices count. O(T) time and
// about 16 bytes per triangle of scratch memory.
EdgeCounts count_edges(const MeshView& mesh);

// count_edges of the last mesh asked about, kept while its triangle indices and vertex count stay
// the same (the frames of a deforming mesh share them: 8 ms saved a frame on the 200k-triangle
// dragon for a 0.3 ms comparison). The indices are compared in full, so a different mesh is never
// taken for the kept one. Holds a copy of the indices (12 bytes a triangle).
class EdgeCountCache {
 public:
  EdgeCounts operator()(const MeshView& mesh);
  std::size_t bytes() const { return triangles_.capacity() * sizeof(std::int32_t); }
  void clear();

 private:
  std::vector<std::int32_t> triangles_;
  std::int64_t num_vertices_ = -1;
  EdgeCounts counts_;
};

}  // namespace lucent
