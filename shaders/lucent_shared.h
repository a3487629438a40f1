// Shared by C++ (native/src/gpu) and GLSL (shaders/*.comp): binding indices and the layouts of the
// uniform blocks, written in the common subset of both languages. Every block holds 4-byte scalars
// only, so std140 packs them exactly like the C++ struct (size a multiple of 16, checked in C++).
#ifdef __cplusplus
#pragma once
#include <cstdint>
namespace lucent::gpu::shared {
typedef std::int32_t lu_int;
typedef std::uint32_t lu_uint;
typedef float lu_float;
#define LUCENT_BLOCK(name, members) \
  struct name {                     \
    members                         \
  };
#else
#define lu_int int
#define lu_uint uint
#define lu_float float
#define LUCENT_BLOCK(name, members) layout(std140, binding = LUCENT_BIND_PARAMS) uniform name{members} P;
#endif

// Uniform block binding (every stage has exactly one parameter block).
#define LUCENT_BIND_PARAMS 0

// Shader storage bindings.
#define LUCENT_BIND_DIST 0      // float[count]: path values n(v) of one channel, +inf = none
#define LUCENT_BIND_HALFCOST 1  // float[count]: voxel_size * sigma / 2 of one channel, < 0 outside the mask
#define LUCENT_BIND_ACTIVE 2    // uint[tiles]: tile must be relaxed in this pass
#define LUCENT_BIND_NEXT 3      // uint[tiles]: tile must be relaxed in the next pass
#define LUCENT_BIND_COUNTER 4   // uint[1]: tiles that changed in this pass
#define LUCENT_BIND_FIELD 5     // float[count*C]: a channels-last voxel field (radiance)
#define LUCENT_BIND_VALID 6     // uint[count/4]: voxel may be sampled (0/1 bytes, four to a uint)
#define LUCENT_BIND_POINTS 7    // float[3*P]: world-space sample points
#define LUCENT_BIND_OUT 8       // float[...]: output of a stage
#define LUCENT_BIND_FT 9        // float[count]: exit transmittance per voxel (several media)

// Stages 1-3 (voxelize_*.comp, rsm_*.comp, seeds.comp, medium.comp). Indices stay below 16, the
// smallest GL_MAX_SHADER_STORAGE_BUFFER_BINDINGS an implementation may have; a stage binds at most
// eight buffers (medium.comp), the smallest GL_MAX_COMPUTE_SHADER_STORAGE_BLOCKS.
#define LUCENT_BIND_VERTS 10    // float[3*V]: mesh vertices, metres
#define LUCENT_BIND_TRIS 11     // int[3*T]: triangle vertex indices
#define LUCENT_BIND_SOLID 12    // uint[nx*ny*wz]: solid parity bits, bit k%32 of word (i*ny+j)*wz+k/32
#define LUCENT_BIND_SURFACE 13  // uint[nx*ny*wz]: surface bits, same layout
#define LUCENT_BIND_DOUBLES 14  // double[]: a stage's double parameters (grid, view), std430
#define LUCENT_BIND_VOTE 15     // uint[2*nx*ny*wz]: Vote only: y-column then x-column parity bits, solid's layout
#define LUCENT_BIND_ODD 4       // uint[nx*ny + nx*nz + ny*nz]: Vote only: crossing-count parity of each z, y, x column
#define LUCENT_BIND_DEPTH 2     // uint[w*h]: RSM depth test, float bits of t (positive floats order as uints)
#define LUCENT_BIND_WINNER 3    // uint[w*h]: RSM winner, lowest triangle index among the nearest
#define LUCENT_BIND_ACCUM 5     // uint[count*Ci]: irradiance P in 64-bit fixed point, low words
#define LUCENT_BIND_ACCUM_HI 6  // uint[count*Ci]: the high words (two buffers: each fits a 128 MiB block at 256^3)
#define LUCENT_BIND_TRI_ETA 9   // float[T]: IOR per triangle (several media)
#define LUCENT_BIND_NORM 7      // float[count*Ci]: calibrated normalization N per voxel (several media)
#define LUCENT_BIND_MEDIA 2     // int[count]: medium index per voxel (assign_media), -1 outside the mask
#define LUCENT_BIND_TABLE 3     // float[M*K]: a per-medium table (medium.comp: sigma_t RGB; media_table.comp: any K)
#define LUCENT_BIND_DENSITY0 5  // float[]: density channel 0 (medium.comp), or all channels interleaved
#define LUCENT_BIND_DENSITY1 6  // float[]: density channel 1 planar (or the interleaved buffer again)
#define LUCENT_BIND_DENSITY2 7  // float[]: density channel 2 planar (or the interleaved buffer again)

#define LUCENT_LINEAR_GROUP 256   // local size of the one-dimensional stages
#define LUCENT_TRIANGLE_GROUP 64  // local size of the per-triangle stages (voxelize_columns, rsm_raster)

// Relaxation tiles (block fast-iterative method): TILE^3 voxels per work group, one invocation per
// voxel, with a one-voxel halo in shared memory.
#define LUCENT_TILE 8
#define LUCENT_TILE_HALO (LUCENT_TILE + 2)
#define LUCENT_MAX_LOCAL_ITERATIONS 64

// paths_mark.comp and paths_relax.comp (a GLSL stage defines LUCENT_STAGE_PATHS before the include).
#if defined(__cplusplus) || defined(LUCENT_STAGE_PATHS)
LUCENT_BLOCK(PathsParams, lu_int nx; lu_int ny; lu_int nz; lu_int connectivity; lu_int tiles_x; lu_int tiles_y;
             lu_int tiles_z; lu_int pad0; lu_float cutoff; lu_float pad1; lu_float pad2; lu_float pad3;)
#endif

// radiance.comp: Eq. 1 on one channel of the path field, written into a channels-last field.
#if defined(__cplusplus) || defined(LUCENT_STAGE_RADIANCE)
LUCENT_BLOCK(RadianceParams, lu_uint count; lu_int channels; lu_int channel; lu_int ft_per_voxel; lu_float ft;
             lu_float pad0; lu_float pad1; lu_float pad2;)
#endif

// sample.comp: renormalized trilinear sampling of a channels-last field at points (radiance.h).
#if defined(__cplusplus) || defined(LUCENT_STAGE_SAMPLE)
// Origin and voxel size travel as float pairs (hi + lo == the double value to ~1e-14) so the
// shader rebuilds the CPU's double grid coordinate. valid_bits: the valid mask is the GPU-resident
// solid | surface bits (LUCENT_BIND_SOLID, LUCENT_BIND_SURFACE; wz words per column) instead of
// the byte buffer at LUCENT_BIND_VALID.
LUCENT_BLOCK(SampleParams, lu_int nx; lu_int ny; lu_int nz; lu_int channels; lu_uint num_points; lu_float origin_x;
             lu_float origin_y; lu_float origin_z; lu_float voxel_size; lu_float origin_lo_x; lu_float origin_lo_y;
             lu_float origin_lo_z; lu_float voxel_size_lo; lu_int valid_bits; lu_int wz; lu_float pad2;)
#endif

// voxelize_columns.comp and voxelize_prefix.comp. Doubles (origin, 1/h) in LUCENT_BIND_DOUBLES:
// [0..2] origin, [3] 1 / voxel_size, as voxelize.cpp computes them.
#if defined(__cplusplus) || defined(LUCENT_STAGE_VOXELIZE)
LUCENT_BLOCK(VoxelizeParams, lu_int nx; lu_int ny; lu_int nz; lu_int wz; lu_uint num_triangles; lu_uint num_vertices;
             lu_uint first; lu_int vote; lu_int pass; lu_int pad0; lu_int pad1; lu_int pad2;)
#endif

// rsm_raster.comp and rsm_inject.comp: one view of rsm.cpp (ortho sun or a perspective cube face).
// Doubles in LUCENT_BIND_DOUBLES: [0..2] o, [3..5] e1, [6..8] e2, [9..11] d, [12] x0, [13] y0,
// [14] dx, [15] dy, [16..18] flux (sun: E pitch^2; perspective: I per eye), [19..21] spot/area
// axis, [22] cos of the spot's half angle, [23] spot smooth width (cosine), [24..26] grid origin,
// [27] voxel size, [28] Eq. 3 scale 1/(pitch^2 N^2), [29] fixed-point scale S, [30] eta.
#if defined(__cplusplus) || defined(LUCENT_STAGE_RSM)
LUCENT_BLOCK(RsmViewParams, lu_int w; lu_int h; lu_int ortho; lu_int pass; lu_uint num_triangles; lu_int light_type;
             lu_int channels; lu_int per_triangle_eta; lu_int nx; lu_int ny; lu_int nz; lu_int wz; lu_uint first;
             lu_int pad0; lu_int pad1; lu_int pad2;)
#endif

// seeds.comp (Eq. 2 from the fixed-point P, into one planar channel of the path field). Its doubles:
// [0] 1/S, [1] the calibrated normalization N of this channel (1 for the paper model), used unless
// norm_per_voxel, where N comes per voxel from LUCENT_BIND_NORM.
#if defined(__cplusplus) || defined(LUCENT_STAGE_SEEDS)
LUCENT_BLOCK(SeedParams, lu_uint count; lu_int channels; lu_int channel; lu_int wz; lu_int nz; lu_float cutoff;
             lu_float half_cost; lu_int norm_per_voxel;)
#endif

// medium.comp: scale * sigma of one channel in the medium mask (solid | surface bits), outside
// elsewhere; sigma is build_sigma's (medium.cpp) from the per-medium sigma_t table (medium index
// per voxel if per_voxel_media, else medium 0) times the density (density_channels 0: none; 1 or 3
// channels, value c of voxel v at density_c[v * density_stride + (density_stride == 1 ? 0 : c)]).
// is_uniform: no table, no density: sigma is the constant uniform_sigma (the host's build_sigma).
// media_table.comp: out[v*K + k] = table[m*K + k] with m the voxel's medium (fallback if < 0).
#if defined(__cplusplus) || defined(LUCENT_STAGE_MEDIUM)
LUCENT_BLOCK(MediumParams, lu_uint count; lu_int nz; lu_int wz; lu_int channels; lu_int channel; lu_int is_uniform;
             lu_int per_voxel_media; lu_int density_channels; lu_int density_stride; lu_float scale; lu_float outside;
             lu_float uniform_sigma; lu_int table_width; lu_int fallback; lu_int pad0; lu_int pad1;)
#endif

// diffusion_*.comp: the multigrid of multigrid.h on one level (and its coarser neighbour for the
// transfers). Levels are padded by one voxel on every side; count is the padded voxel count.
#define LUCENT_BIND_DF_X 0        // float[count]: solution of the level
#define LUCENT_BIND_DF_B 1        // float[count]: right-hand side of the level
#define LUCENT_BIND_DF_INV 2      // float[count]: 1 / diag, 0 on inactive voxels
#define LUCENT_BIND_DF_CX 3       // float[count]: conductance to the +x neighbour
#define LUCENT_BIND_DF_CY 4       // float[count]: conductance to the +y neighbour
#define LUCENT_BIND_DF_CZ 5       // float[count]: conductance to the +z neighbour
#define LUCENT_BIND_DF_R 6        // float[count]: residual b - A x of the level
#define LUCENT_BIND_DF_DIAG 7     // float[count]: the diagonal
#define LUCENT_BIND_DF_COARSE 8   // float[coarse_count]: the coarser level's solution (prolong) or rhs (restrict)
#define LUCENT_BIND_DF_PARTIAL 9  // float[groups]: per-work-group sums of squares (diffusion_norm.comp)
#define LUCENT_BIND_DF_SIGMA_T 8  // diffusion_inject.comp: float[count*C] sigma_t', then float[count] eta if per voxel
#if defined(__cplusplus) || defined(LUCENT_STAGE_DIFFUSION)
LUCENT_BLOCK(DiffusionLevelParams, lu_int nx; lu_int ny; lu_int nz; lu_int colour; lu_int cnx; lu_int cny; lu_int cnz;
             lu_uint count; lu_uint coarse_count; lu_int pad0; lu_int pad1; lu_int pad2;)
#endif

#if !defined(__cplusplus) && defined(LUCENT_STAGE_DIFFUSION)
// Padded coordinates of padded index v on a level of interior dimensions n.
ivec3 lucent_df_coords(uint v, ivec3 n) {
  int pz = n.z + 2, py = n.y + 2;
  int iv = int(v);
  return ivec3(iv / (py * pz), (iv / pz) % py, iv % pz);
}
int lucent_df_index(ivec3 g, ivec3 n) { return (g.x * (n.y + 2) + g.y) * (n.z + 2) + g.z; }
bool lucent_df_interior(ivec3 g, ivec3 n) { return all(greaterThanEqual(g, ivec3(1))) && all(lessThanEqual(g, n)); }
#endif

#ifndef __cplusplus
// The one-dimensional stages are dispatched as (gx, gy, 1) groups of LUCENT_LINEAR_GROUP, gx at most
// 65535 (the GL minimum, and llvmpipe's limit): a 256^3 grid needs 65536 groups. dispatch_linear
// in gl_worker.h is the host half.
uint lucent_linear_id() {
  return gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * uint(LUCENT_LINEAR_GROUP);
}
#endif

#if !defined(__cplusplus) && defined(LUCENT_STAGE_PATHS)
// True when the voxel at local tile coordinates l lies on the side of its tile that faces the
// neighbour tile at offset o (each component -1, 0 or 1): only then is it in that tile's halo.
bool lucent_on_side(ivec3 o, ivec3 l) {
  for (int a = 0; a < 3; ++a) {
    if (o[a] < 0 && l[a] != 0) return false;
    if (o[a] > 0 && l[a] != LUCENT_TILE - 1) return false;
  }
  return true;
}
#endif

#ifdef __cplusplus
}  // namespace lucent::gpu::shared
#endif
