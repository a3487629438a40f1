// The medium's edge costs on the GPU (shaders/medium.comp, shaders/media_table.comp) and
// gpu::build_sigma. The per-voxel inputs (assign_media's ids, evaluate_density's values: CPU code)
// go up once per bake with a table of each medium's sigma_t, and every channel's edge costs are
// written on the GPU, so no channel needs a host loop or an upload of its own (issue 16).
#include <cstdlib>
#include <cstring>
#include <string>

#include "gl_worker.h"
#include "lucent/errors.h"
#include "lucent/gpu.h"

namespace lucent::gpu {
namespace detail {

MediumBuffers upload_medium(GlContext& gl, const std::vector<Medium>& media, const std::int32_t* voxel_media,
                            const DensityField* density, std::size_t count) {
  const std::size_t block = static_cast<std::size_t>(gl.limits().max_ssbo_block_bytes);
  if (count * 4 > block || media.size() * 12 > block)
    throw BudgetExceeded("gpu: the medium exceeds GL_MAX_SHADER_STORAGE_BLOCK_SIZE");
  MediumBuffers b;
  std::vector<float> table(media.size() * 3);
  for (std::size_t k = 0; k < media.size(); ++k)
    for (int c = 0; c < 3; ++c) table[k * 3 + c] = media[k].sigma_t[c];
  b.table = Buffer(table.size() * 4, table.data());
  b.per_voxel_media = voxel_media != nullptr;
  b.media = voxel_media ? Buffer(count * 4, voxel_media) : Buffer(4);
  if (density) {
    const int dc = density->channels;
    b.density_channels = dc;
    // LUCENT_GPU_DENSITY_PLANES=1 takes the planes whatever fits: the tests' way to reach them
    // without a grid of 2^24 voxels.
    const char* planes = std::getenv("LUCENT_GPU_DENSITY_PLANES");
    const bool force_planes = planes && std::string(planes) == "1";
    if (dc == 1 || (count * 4 * dc <= block && !force_planes)) {
      b.density_stride = dc;
      b.density.emplace_back(count * 4 * dc, density->data);
    } else {  // three planes, each within the block size (a luminance bake: the volume is one channel)
      b.density_stride = 1;
      std::vector<float> plane(count);
      for (int c = 0; c < dc; ++c) {
        for (std::size_t v = 0; v < count; ++v) plane[v] = density->data[v * dc + c];
        b.density.emplace_back(count * 4, plane.data());
      }
    }
  }
  gl.check_gl("medium upload");
  return b;
}

void medium_gl(GlContext& gl, Buffer& ubo, const VoxelBits& bits, const MediumBuffers* medium, float uniform_sigma,
               const GridSpec& spec, int channels, int channel, float scale, float outside, const Buffer& out) {
  const std::size_t count = spec.count();
  shared::MediumParams p{};
  p.count = static_cast<std::uint32_t>(count);
  p.nz = spec.dims.z;
  p.wz = bits.wz;
  p.channels = channels;
  p.channel = channel;
  p.is_uniform = medium ? 0 : 1;
  p.uniform_sigma = uniform_sigma;
  p.per_voxel_media = medium && medium->per_voxel_media ? 1 : 0;
  p.density_channels = medium ? medium->density_channels : 0;
  p.density_stride = medium ? medium->density_stride : 1;
  p.scale = scale;
  p.outside = outside;
  glUseProgram(gl.program("medium.comp"));
  set_params(ubo, p);
  bits.solid.bind_storage(LUCENT_BIND_SOLID);
  bits.surface.bind_storage(LUCENT_BIND_SURFACE);
  out.bind_storage(LUCENT_BIND_HALFCOST);
  // Every binding gets a buffer; the shader reads only those its parameters name.
  const Buffer& any = medium ? medium->table : bits.solid;
  (medium ? medium->media : any).bind_storage(LUCENT_BIND_MEDIA);
  any.bind_storage(LUCENT_BIND_TABLE);
  const GLuint dens[3] = {LUCENT_BIND_DENSITY0, LUCENT_BIND_DENSITY1, LUCENT_BIND_DENSITY2};
  for (int c = 0; c < 3; ++c) {
    const Buffer* d = &any;
    if (medium && !medium->density.empty()) d = &medium->density[medium->density.size() == 1 ? 0 : std::size_t(c)];
    d->bind_storage(dens[c]);
  }
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  dispatch_linear(count);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  gl.check_gl("medium");
}

void media_table_gl(GlContext& gl, Buffer& ubo, const MediumBuffers& medium, const std::vector<float>& table, int width,
                    int fallback, std::size_t count, const Buffer& out) {
  shared::MediumParams p{};
  p.count = static_cast<std::uint32_t>(count);
  p.table_width = width;
  p.fallback = fallback;
  Buffer t(table.size() * 4, table.data());
  glUseProgram(gl.program("media_table.comp"));
  set_params(ubo, p);
  medium.media.bind_storage(LUCENT_BIND_MEDIA);
  t.bind_storage(LUCENT_BIND_TABLE);
  out.bind_storage(LUCENT_BIND_OUT);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  dispatch_linear(count);
  glMemoryBarrier(GL_ALL_BARRIER_BITS);
  gl.check_gl("media_table");
}

}  // namespace detail

void build_sigma(const std::vector<Medium>& media, const std::int32_t* voxel_media, const DensityField* density,
                 const GridSpec& spec, const std::uint8_t* mask, int channels, float* sigma) {
  // lucent::build_sigma's checks and messages.
  if (media.empty()) throw InvalidArgument("build_sigma: no media");
  if (channels != 1 && channels != 3) throw InvalidArgument("build_sigma: channels must be 1 or 3");
  if (density &&
      (density->spec.dims != spec.dims || (density->channels != 1 && density->channels != 3) || !density->data))
    throw InvalidArgument("build_sigma: the density must be 1 or 3 channels on the bake grid");
  if (double(spec.dims.x) * spec.dims.y * spec.dims.z >= 2147483647.0)
    throw BudgetExceeded("build_sigma: grid too large for the gpu backend: over 2^31 voxels");
  const std::size_t count = spec.count();
  if (count == 0) return;
  detail::GlWorker::instance().run(
      [&](detail::GlContext& gl, detail::JobState&) {
        detail::VoxelBits bits;
        detail::upload_bits(mask, spec, bits);
        detail::MediumBuffers mb = detail::upload_medium(gl, media, voxel_media, density, count);
        detail::Buffer ubo, out(count * 4);
        std::vector<float> plane(count);
        for (int c = 0; c < channels; ++c) {
          // scale 1: 1 * sigma is sigma itself; 0 outside the mask, as build_sigma writes.
          detail::medium_gl(gl, ubo, bits, &mb, 0.f, spec, channels, c, 1.f, 0.f, out);
          out.download(plane.data(), count * 4);
          for (std::size_t v = 0; v < count; ++v) sigma[v * channels + c] = plane[v];
        }
        gl.check_gl("build_sigma readback");
      },
      nullptr);
}

}  // namespace lucent::gpu
