#version 430
// One pass of block relaxation (a block fast-iterative method, Jeong & Whitaker 2008, on the
// graph of shortest_paths.h): every active tile loads itself plus a one-voxel halo into shared
// memory, runs in-place sweeps n(v) = min(n(v), n(u) + |offset| * (hc(u) + hc(v))) until the tile
// stops changing, writes back, and marks the neighbour tiles whose halo it changed for the next
// pass. The host repeats passes until no tile changes.
//
// Why the answer is exact and bitwise reproducible: the update is monotone and values only go
// down, so every order of updates (stale halos read while a neighbour is being written included)
// ends at the same fixed point, the greatest one below the seeds: the float solution of the
// Bellman equations, which is Dijkstra's answer up to float rounding. hc(v) = voxel_size * sigma(v) / 2,
// negative outside the mask (never entered).
#define LUCENT_STAGE_PATHS
#include "lucent_shared.h"

layout(local_size_x = LUCENT_TILE, local_size_y = LUCENT_TILE, local_size_z = LUCENT_TILE) in;

layout(std430, binding = LUCENT_BIND_DIST) coherent buffer Dist { float dist[]; };
layout(std430, binding = LUCENT_BIND_HALFCOST) readonly buffer HalfCost { float half_cost[]; };
layout(std430, binding = LUCENT_BIND_ACTIVE) readonly buffer Active { uint tile_active[]; };
layout(std430, binding = LUCENT_BIND_NEXT) buffer Next { uint next_active[]; };
layout(std430, binding = LUCENT_BIND_COUNTER) buffer Counter { uint changed_tiles; };

const int H = LUCENT_TILE_HALO;
const int HALO_COUNT = H * H * H;
const int TILE_COUNT = LUCENT_TILE * LUCENT_TILE * LUCENT_TILE;

shared float s_d[HALO_COUNT];  // path values of the tile and its halo
shared float s_h[HALO_COUNT];  // half costs; < 0: outside the grid or the mask
shared uint s_flag[3];         // "something changed" per sweep, rotating
shared uint s_any;             // something changed in this pass

void main() {
  ivec3 tile = ivec3(gl_WorkGroupID.zyx);
  int tile_index = (tile.x * P.tiles_y + tile.y) * P.tiles_z + tile.z;
  if (tile_active[tile_index] == 0u) return;  // uniform over the work group

  const float INF = uintBitsToFloat(0x7F800000u);
  ivec3 l = ivec3(gl_LocalInvocationID.zyx);
  int lindex = int(gl_LocalInvocationIndex);
  ivec3 base = tile * LUCENT_TILE - 1;
  for (int i = lindex; i < HALO_COUNT; i += TILE_COUNT) {
    ivec3 h = ivec3(i / (H * H), (i / H) % H, i % H);
    ivec3 g = base + h;
    bool in_grid = all(greaterThanEqual(g, ivec3(0))) && g.x < P.nx && g.y < P.ny && g.z < P.nz;
    int gi = (g.x * P.ny + g.y) * P.nz + g.z;
    s_d[i] = in_grid ? dist[gi] : INF;  // the host leaves voxels outside the mask at +inf
    s_h[i] = in_grid ? half_cost[gi] : -1.0;
  }
  if (lindex == 0) {
    s_flag[0] = 0u;
    s_flag[1] = 0u;
    s_flag[2] = 0u;
    s_any = 0u;
  }
  barrier();

  ivec3 v = base + 1 + l;
  int me = ((l.x + 1) * H + (l.y + 1)) * H + (l.z + 1);
  float hu = s_h[me];
  bool inside = hu >= 0.0;  // false outside the grid too
  float d0 = s_d[me];
  float d = d0;
  // Neighbours ordered faces, edges, corners, so 6/18/26-connectivity is a prefix of the list.
  // Masked and out-of-grid neighbours hold +inf, which no min() picks: the loop needs no branch.
  const int S = H * H;
  const int OFF[26] = int[26](
      S, -S, H, -H, 1, -1,
      S + H, S - H, -S + H, -S - H, S + 1, S - 1, -S + 1, -S - 1, H + 1, H - 1, -H + 1, -H - 1,
      S + H + 1, S + H - 1, S - H + 1, S - H - 1, -S + H + 1, -S + H - 1, -S - H + 1, -S - H - 1);
  // Edge length |offset| in voxels: 1, sqrt 2, sqrt 3 (shortest_paths.h).
  const float SQ2 = 1.41421356237, SQ3 = 1.73205080757;
  const float LEN[26] = float[26](1.0, 1.0, 1.0, 1.0, 1.0, 1.0,
      SQ2, SQ2, SQ2, SQ2, SQ2, SQ2, SQ2, SQ2, SQ2, SQ2, SQ2, SQ2,
      SQ3, SQ3, SQ3, SQ3, SQ3, SQ3, SQ3, SQ3);
  int neighbours = P.connectivity;
  bool converged = false;
  for (int it = 0; it < LUCENT_MAX_LOCAL_ITERATIONS; ++it) {
    float best = d;
    if (inside) {
      for (int o = 0; o < neighbours; ++o) {
        int n = me + OFF[o];
        best = min(best, s_d[n] + LEN[o] * (hu + s_h[n]));
      }
      if (best > P.cutoff) best = d;  // values past the cutoff are never propagated
    }
    // In place, like Gauss-Seidel: a neighbour may see this write within the same sweep (or not;
    // both are valid upper bounds, see the note at the top), which moves a front further per sweep
    // where invocations run in order (llvmpipe). Three flags rotate so the one reset here was last
    // read two sweeps ago, before the previous barrier.
    if (lindex == 0) s_flag[(it + 1) % 3] = 0u;
    if (best < d) {
      d = best;
      s_d[me] = d;
      s_flag[it % 3] = 1u;
    }
    barrier();  // every write of this sweep is visible
    if (s_flag[it % 3] == 0u) {
      converged = true;
      break;
    }
  }

  if (d < d0) {
    dist[(v.x * P.ny + v.y) * P.nz + v.z] = d;
    s_any = 1u;
    for (int o = 0; o < 27; ++o) {
      ivec3 off = ivec3(o / 9, (o / 3) % 3, o % 3) - 1;
      if (o == 13 || !lucent_on_side(off, l)) continue;
      ivec3 t = tile + off;
      if (any(lessThan(t, ivec3(0))) || t.x >= P.tiles_x || t.y >= P.tiles_y || t.z >= P.tiles_z) continue;
      next_active[(t.x * P.tiles_y + t.y) * P.tiles_z + t.z] = 1u;
    }
  }
  barrier();
  if (lindex == 0 && s_any != 0u) {
    atomicAdd(changed_tiles, 1u);
    // The sweep cap was hit: the tile is not yet at its own fixed point, so it runs again.
    if (!converged) next_active[tile_index] = 1u;
  }
}
