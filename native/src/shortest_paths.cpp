// Exact multi-source shortest optical paths on the implicit voxel graph.
//
// Label-setting with an exact bucket queue (Dial 1969; Dinitz 1978): buckets of width delta = the
// smallest edge weight. Every tentative distance in the current bucket [k*delta, (k+1)*delta) is
// final, because a path through another node of the same bucket adds an edge of weight >= delta and
// so lands in a later bucket. The nodes of one bucket therefore cannot improve each other and are
// relaxed in parallel (Delta-stepping with no re-relaxation phase). Each distance is the exact
// minimum over its candidates, so the result does not depend on the order or the thread count.
// Buckets live on a ring that spans the largest edge weight, so memory is O(voxels). Where delta is
// zero or the ring would be enormous (sigma spanning many decades) a binary heap takes over.
// Distances are float32, the precision the caller gets; each candidate is one float sum.
#include "lucent/shortest_paths.h"

#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <memory>
#include <queue>
#include <string>
#include <utility>
#include <vector>

#include "lucent/errors.h"
#include "lucent/resources.h"
#include "populated_allocator.h"

namespace lucent {
namespace {

template <class T>
using Scratch = std::vector<T, PopulatedAllocator<T>>;

constexpr double kInfD = std::numeric_limits<double>::infinity();
constexpr float kInfF = std::numeric_limits<float>::infinity();
constexpr std::int64_t kMaxRingBuckets = std::int64_t(1) << 20;  // past this, a heap is cheaper
constexpr std::size_t kPollEvery = std::size_t(1) << 15;         // settled nodes between polls
constexpr std::size_t kParallelBucket = 8192;                    // smaller buckets run serially
const double kSqrt2 = std::sqrt(2.0), kSqrt3 = std::sqrt(3.0);

// The padded problem of one channel. A one-voxel border of closed voxels on every side removes the
// bounds checks from the inner loop, and a closed voxel's half cost is +inf, so a step into it costs
// +inf and never improves anything: no mask test either.
struct PaddedGrid {
  glm::ivec3 dims;           // padded dimensions
  Scratch<float> half_cost;  // voxel_size * sigma / 2 per unit step length; +inf when closed
  // The 26 neighbours as 9 rows of three along z: row r holds the voxels at (dx, dy, -1..1), so
  // one 4-wide load covers a row (lane 3 is ignored). lengths[r] holds the step lengths of the
  // row's lanes, +inf for a lane the connectivity excludes (and for u itself), so an excluded
  // neighbour's candidate is +inf: never an improvement. excluded[r] is 1 in those lanes and 0 in
  // the others; it is added to the half-cost sum so that an excluded lane never computes inf * 0
  // (a NaN, and an invalid-operation trap) when both half costs are 0; x + 0 keeps used lanes exact.
  std::int64_t row_offset[9];  // offset of the row's dz = -1 voxel from u
  alignas(16) float lengths[9][4];
  alignas(16) float excluded[9][4];
  // Candidate bit 3r + lane of relax()'s improvement mask: its offset from u, and its slot in the
  // flattened [9][4] candidate array.
  std::int64_t lane_offset[27];
  int lane_slot[27];

  std::size_t index(int i, int j, int k) const { return (static_cast<std::size_t>(i) * dims.y + j) * dims.z + k; }
};

void make_stencil(PaddedGrid& g, int connectivity) {
  const float inf = std::numeric_limits<float>::infinity();
  int r = 0;
  for (int dx = -1; dx <= 1; ++dx)
    for (int dy = -1; dy <= 1; ++dy, ++r) {
      g.row_offset[r] = (static_cast<std::int64_t>(dx) * g.dims.y + dy) * g.dims.z - 1;
      for (int dz = -1; dz <= 1; ++dz) {
        int order = std::abs(dx) + std::abs(dy) + std::abs(dz);
        bool used = order > 0 && !(connectivity == 6 && order > 1) && !(connectivity == 18 && order > 2);
        g.lengths[r][dz + 1] = used ? static_cast<float>(std::sqrt(static_cast<double>(order))) : inf;
        g.excluded[r][dz + 1] = used ? 0.f : 1.f;
      }
      for (int lane = 0; lane < 3; ++lane) {
        g.lane_offset[3 * r + lane] = g.row_offset[r] + lane;
        g.lane_slot[3 * r + lane] = 4 * r + lane;
      }
      g.lengths[r][3] = inf;
      g.excluded[r][3] = 1.f;
    }
}

}  // namespace

// Scratch arrays of one channel's solve, reused by every channel of a call and, through a
// PathScratch, by the caller's later calls. Only a cache of memory, never of results (every array
// is reset before use).
struct PathScratch::Impl {
  PaddedGrid g;
  Scratch<float> dist;
  Scratch<std::uint32_t> tag;      // the bucket queue's tags when several threads relax a bucket
  Scratch<std::uint64_t> settled;  // its settled bits when one thread does
  std::size_t bytes() const {
    return g.half_cost.capacity() * sizeof(float) + dist.capacity() * sizeof(float) +
           tag.capacity() * sizeof(std::uint32_t) + settled.capacity() * sizeof(std::uint64_t);
  }
};

PathScratch::PathScratch() : impl_(std::make_unique<Impl>()) {}
PathScratch::~PathScratch() = default;
PathScratch::PathScratch(PathScratch&&) noexcept = default;
PathScratch& PathScratch::operator=(PathScratch&&) noexcept = default;
std::size_t PathScratch::bytes() const { return impl_ ? impl_->bytes() : 0; }

namespace {

// Distance storage (float32: the path values the caller gets): plain for one thread, a lock-free
// atomic minimum for several.
struct SerialDist {
  float* d;
  bool lower(std::size_t v, float dv) const {
    if (dv < d[v]) {
      d[v] = dv;
      return true;
    }
    return false;
  }
};
struct AtomicDist {
  float* d;
  bool lower(std::size_t v, float dv) const {
    auto* p = reinterpret_cast<std::uint32_t*>(d + v);
    std::uint32_t bits = __atomic_load_n(p, __ATOMIC_RELAXED), want;
    float cur;
    std::memcpy(&cur, &bits, sizeof cur);
    std::memcpy(&want, &dv, sizeof want);
    while (dv < cur) {
      if (__atomic_compare_exchange_n(p, &bits, want, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) return true;
      std::memcpy(&cur, &bits, sizeof cur);
    }
    return false;
  }
  float load(std::size_t v) const {
    std::uint32_t bits = __atomic_load_n(reinterpret_cast<std::uint32_t*>(d + v), __ATOMIC_RELAXED);
    float x;
    std::memcpy(&x, &bits, sizeof x);
    return x;
  }
};

// Relaxes the neighbours of u (value du) and calls push(v, dv) for each improvement. dist starts at
// the cutoff bound, so "improves" already means "within the cutoff". Each row of three neighbours
// is one SSE load of half costs and one of distances. The nine rows' comparisons are gathered into
// one 27-bit mask first and only its set bits (about 1.5 per settled voxel) are visited: a branch
// per row mispredicts often, and the branch-free form measured 10-22 % faster (issue 16).
template <class Dist, class Push>
inline void relax(const PaddedGrid& g, const Dist& dist, std::size_t u, float du, Push&& push) {
  const float* hc = g.half_cost.data();
  const __m128 hu = _mm_set1_ps(hc[u]), d0 = _mm_set1_ps(du);
  alignas(16) float cand[9][4];
  std::uint32_t better = 0;
  for (int r = 0; r < 9; ++r) {
    const std::size_t v0 = static_cast<std::size_t>(static_cast<std::int64_t>(u) + g.row_offset[r]);
    const __m128 half = _mm_add_ps(_mm_add_ps(hu, _mm_loadu_ps(hc + v0)), _mm_load_ps(g.excluded[r]));
    const __m128 c = _mm_add_ps(d0, _mm_mul_ps(_mm_load_ps(g.lengths[r]), half));
    _mm_store_ps(cand[r], c);
    const int row_better = _mm_movemask_ps(_mm_cmplt_ps(c, _mm_loadu_ps(dist.d + v0))) & 7;
    better |= static_cast<std::uint32_t>(row_better) << (3 * r);
  }
  const float* flat = &cand[0][0];
  while (better) {
    const int b = __builtin_ctz(better);
    better &= better - 1;
    const std::size_t v = static_cast<std::size_t>(static_cast<std::int64_t>(u) + g.lane_offset[b]);
    const float dv = flat[g.lane_slot[b]];
    if (dist.lower(v, dv)) push(v, dv);
  }
}

// Polls from the calling thread only, and lets every thread see a stop.
struct Poller {
  RegionGuard* guard;
  std::size_t total;
  bool is_caller = true;  // only the calling thread may call the interrupter
  std::size_t settled = 0;
  std::size_t next = kPollEvery;
  // Called between units of work; returns true to stop.
  bool stop(std::size_t done) {
    settled += done;
    if (is_caller && settled >= next) {
      next = settled + kPollEvery;
      guard->poll(static_cast<double>(settled) / static_cast<double>(std::max<std::size_t>(total, 1)));
    }
    return guard->stopped();
  }
};

// Sources sorted by value, fed to the queue as their turn comes.
struct Source {
  double value;
  std::size_t index;
  bool operator<(const Source& o) const { return value < o.value || (value == o.value && index < o.index); }
};

void solve_heap(const PaddedGrid& g, Scratch<float>& dist, const std::vector<Source>& sources, Poller& poll) {
  using Entry = std::pair<double, std::size_t>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> heap;
  std::vector<std::uint8_t> settled(dist.size(), 0);
  for (const Source& s : sources) heap.push({s.value, s.index});
  SerialDist d{dist.data()};
  std::size_t since = 0;
  while (!heap.empty()) {
    auto [du, u] = heap.top();
    heap.pop();
    if (settled[u] || du > dist[u]) continue;
    settled[u] = 1;
    if (++since == 4096 && (since = 0, poll.stop(4096))) return;
    relax(g, d, u, static_cast<float>(du), [&](std::size_t v, float dv) { heap.push({dv, v}); });
  }
}

// Bucket queue, in one of two forms.
// - One thread: a settled bit per node, and no de-duplication. A node improved twice within one
//   bucket is queued twice and settled by whichever entry comes first; an entry whose node is
//   already settled is stale and skipped (distances only fall, so a node's earliest entry is in the
//   bucket of its final value). A bit per node instead of a 32-bit tag, and no tag read on each
//   push, measured 8-13 % faster (issue 16). A settled node improved by float rounding loses its
//   bit and is settled again.
// - Several threads: tag[v] holds the bucket v is queued in (low 31 bits) or kSettled. A node is
//   only re-queued into an earlier bucket, fewer than ring-size buckets away, so 31 bits tell buckets
//   apart, and "earlier" is the smaller distance ahead of the current bucket.
class BucketQueue {
 public:
  static constexpr std::uint32_t kSettled = 0x80000000u, kUnqueued = 0xFFFFFFFFu;

  // tag, settled: scratch storage reused across channels (assign keeps its pages: no new page faults).
  BucketQueue(Scratch<std::uint32_t>& tag, Scratch<std::uint64_t>& settled, std::size_t nodes, std::int64_t ring_needed,
              int threads)
      : tag_(tag), settled_(settled), one_thread_(threads == 1) {
    if (one_thread_)
      settled_.assign((nodes + 63) / 64, 0);
    else
      tag_.assign(nodes, kUnqueued);
    ring_size_ = 1;
    while (ring_size_ < ring_needed) ring_size_ <<= 1;
    lists_.assign(static_cast<std::size_t>(threads), std::vector<std::vector<std::uint32_t>>(ring_size_));
    pushed_.assign(static_cast<std::size_t>(threads), 0);
  }

  static std::uint32_t tag_of(std::int64_t b) { return static_cast<std::uint32_t>(b) & 0x7FFFFFFFu; }
  std::int64_t ring_size() const { return ring_size_; }

  // For a bucket that one thread relaxes, in either form: queue v in bucket b >= current.
  // push_atomic and claim_atomic are the tagged form's for a bucket that several threads relax.
  void push(int thread, std::size_t v, std::int64_t b) {
    if (one_thread_) {
      settled_[v >> 6] &= ~(std::uint64_t(1) << (v & 63));
      list(0, b).push_back(static_cast<std::uint32_t>(v));
      ++pushed_[0];
      return;
    }
    std::uint32_t t = tag_of(b);
    if (tag_[v] == t) return;  // already waiting there
    tag_[v] = t;
    list(thread, b).push_back(static_cast<std::uint32_t>(v));
    ++pushed_[static_cast<std::size_t>(thread)];
  }

  // Parallel version: the tag keeps the earliest bucket (an atomic minimum of the distance ahead of
  // the current bucket). A settled node is only improved by float rounding; it is queued again.
  void push_atomic(int thread, std::size_t v, std::int64_t b, std::int64_t current) {
    const std::uint32_t t = tag_of(b), tk = tag_of(current), ahead = tag_of(b - current);
    std::uint32_t old = __atomic_load_n(&tag_[v], __ATOMIC_RELAXED);
    while (true) {
      bool queued_no_later = (old & kSettled) == 0 && ((old - tk) & 0x7FFFFFFFu) <= ahead;
      if (queued_no_later) return;
      if (__atomic_compare_exchange_n(&tag_[v], &old, t, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) break;
    }
    list(thread, b).push_back(static_cast<std::uint32_t>(v));
    ++pushed_[static_cast<std::size_t>(thread)];
  }

  // Claim u for settling in bucket k; false if stale or taken.
  bool claim(std::size_t u, std::int64_t k) {
    if (one_thread_) {
      const std::uint64_t bit = std::uint64_t(1) << (u & 63);
      if (settled_[u >> 6] & bit) return false;
      settled_[u >> 6] |= bit;
      return true;
    }
    if (tag_[u] != tag_of(k)) return false;
    tag_[u] = kSettled;
    return true;
  }
  bool claim_atomic(std::size_t u, std::int64_t k) {
    std::uint32_t expect = tag_of(k);
    return __atomic_compare_exchange_n(&tag_[u], &expect, kSettled, false, __ATOMIC_RELAXED, __ATOMIC_RELAXED);
  }

  std::vector<std::uint32_t>& list(int thread, std::int64_t b) {
    return lists_[static_cast<std::size_t>(thread)][static_cast<std::size_t>(b & (ring_size_ - 1))];
  }
  // Moves every thread's entries of bucket b into out; returns how many.
  std::size_t take(std::int64_t b, std::vector<std::uint32_t>& out) {
    out.clear();
    for (auto& per_thread : lists_) {
      auto& l = per_thread[static_cast<std::size_t>(b & (ring_size_ - 1))];
      out.insert(out.end(), l.begin(), l.end());
      l.clear();
    }
    taken_ += out.size();
    return out.size();
  }
  bool empty() const {
    std::size_t pushed = 0;
    for (std::size_t p : pushed_) pushed += p;
    return pushed == taken_;
  }

 private:
  Scratch<std::uint32_t>& tag_;
  Scratch<std::uint64_t>& settled_;
  const bool one_thread_;  // the settled-bit form (settled_), else the tagged one (tag_)
  std::int64_t ring_size_;
  std::vector<std::vector<std::vector<std::uint32_t>>> lists_;  // [thread][bucket]
  std::vector<std::size_t> pushed_;                             // entries queued, per thread (stale ones included)
  std::size_t taken_ = 0;                                       // entries taken off the ring
};

void solve_buckets(const PaddedGrid& g, Scratch<float>& dist, Scratch<std::uint32_t>& tag,
                   Scratch<std::uint64_t>& settled, const std::vector<Source>& sources, double delta,
                   std::int64_t ring_needed, int threads, Poller& poll) {
  const double base = sources.front().value;
  const double inv_delta = 1.0 / delta;
  // d >= base, so truncation is floor.
  auto bucket_of = [&](double d) { return static_cast<std::int64_t>((d - base) * inv_delta); };
  BucketQueue q(tag, settled, dist.size(), ring_needed, threads);
  const std::int64_t window = q.ring_size() - 1;
  std::size_t next_source = 0;
  std::int64_t k = bucket_of(sources.front().value);
  std::vector<std::uint32_t> current;
  SerialDist serial{dist.data()};
  AtomicDist atomic{dist.data()};

  while (true) {
    // Sources enter the ring once their bucket is within its window.
    while (next_source < sources.size() && bucket_of(sources[next_source].value) < k + window) {
      const Source& s = sources[next_source++];
      if (s.value <= dist[s.index]) q.push(0, s.index, std::max(bucket_of(s.value), k));
    }
    // Process bucket k as a worklist: rounding can put a relaxed value back into bucket k itself.
    bool any = false;
    while (q.take(k, current) > 0) {
      any = true;
      const std::size_t n = current.size();
      if (threads == 1 || n < kParallelBucket) {
        for (std::uint32_t u : current) {
          if (!q.claim(u, k)) continue;
          relax(g, serial, u, dist[u], [&](std::size_t v, double dv) { q.push(0, v, std::max(bucket_of(dv), k)); });
        }
      } else {
#pragma omp parallel for num_threads(threads) schedule(static)
        for (std::size_t i = 0; i < n; ++i) {
          std::uint32_t u = current[i];
          if (!q.claim_atomic(u, k)) continue;
          int t = omp_get_thread_num();
          relax(g, atomic, u, atomic.load(u),
                [&](std::size_t v, double dv) { q.push_atomic(t, v, std::max(bucket_of(dv), k), k); });
        }
      }
      if (poll.stop(n)) return;
    }
    if (!any && q.empty()) {
      if (next_source == sources.size()) return;
      k = std::max(k + 1, bucket_of(sources[next_source].value));  // jump over the empty stretch
      continue;
    }
    ++k;
  }
}

// The smallest float above x (x itself if infinite): dist starts there, so any candidate that
// improves on it lies within the cutoff.
float cutoff_bound(float cutoff) { return std::isinf(cutoff) ? kInfF : std::nextafter(cutoff, kInfF); }

constexpr std::size_t kKeepWorkspaceBytes = std::size_t(32) << 20;

// The calling thread's kept scratch (each OpenMP worker keeps its own), for solves without a
// caller's PathScratch, lent to one solve at a time and dropped past kKeepWorkspaceBytes. A solve
// started while the thread's scratch is lent out (shortest_paths called again from its own progress
// callback, on the same thread) gets a fresh one of its own: sharing it would resize the outer
// solve's arrays under it (a use-after-free, issue 17).
struct KeptWorkspace {
  PathScratch::Impl ws;
  bool lent = false;
};
class WorkspaceLease {
 public:
  WorkspaceLease() {
    thread_local KeptWorkspace kept;
    if (!kept.lent) {
      kept_ = &kept;
      kept.lent = true;
    }
  }
  ~WorkspaceLease() {
    if (!kept_) return;
    if (kept_->ws.bytes() > kKeepWorkspaceBytes) kept_->ws = PathScratch::Impl();
    kept_->lent = false;
  }
  WorkspaceLease(const WorkspaceLease&) = delete;
  WorkspaceLease& operator=(const WorkspaceLease&) = delete;
  PathScratch::Impl& get() { return kept_ ? kept_->ws : own_; }

 private:
  KeptWorkspace* kept_ = nullptr;
  PathScratch::Impl own_;
};

void solve_channel(PathScratch::Impl& ws, const glm::ivec3& dims, int channels, int c, const float* sigma,
                   const float* seeds, const std::uint8_t* mask, double voxel_size, const PathParams& params,
                   int threads, float* out, Poller& poll) {
  PaddedGrid& g = ws.g;
  g.dims = dims + 2;
  const std::size_t padded = static_cast<std::size_t>(g.dims.x) * g.dims.y * g.dims.z;
  const float cutoff = params.cutoff;
  // Four spare elements past the end: relax() reads rows of three as four lanes.
  g.half_cost.assign(padded + 4, kInfF);
  Scratch<float>& dist = ws.dist;
  dist.assign(padded + 4, cutoff_bound(cutoff));
  std::vector<Source> sources;
  double sigma_min = kInfD, sigma_max = 0.0;

  for (int i = 0; i < dims.x; ++i)
    for (int j = 0; j < dims.y; ++j)
      for (int k = 0; k < dims.z; ++k) {
        std::size_t v = (static_cast<std::size_t>(i) * dims.y + j) * dims.z + k;
        if (mask && !mask[v]) continue;
        std::size_t p = g.index(i + 1, j + 1, k + 1);
        double s = sigma[v * channels + c];
        g.half_cost[p] = static_cast<float>(0.5 * voxel_size * s);
        sigma_min = std::min(sigma_min, s);
        sigma_max = std::max(sigma_max, s);
        float q = seeds[v * channels + c];
        if (q < dist[p]) {
          dist[p] = q;
          sources.push_back({q, p});
        }
      }
  make_stencil(g, params.connectivity);

  if (!sources.empty()) {
    std::sort(sources.begin(), sources.end());
    // An exact bucket width is the smallest possible edge weight: one voxel step through the
    // smallest sigma. The ring must span the largest edge weight (a sqrt3 step through sigma_max).
    // A voxel with sigma = 0 makes delta 0: no bucket width, so the heap (and no 0/0 on the way).
    const double delta = voxel_size * sigma_min;
    const double max_step = params.connectivity == 26 ? kSqrt3 : params.connectivity == 18 ? kSqrt2 : 1.0;
    bool buckets = false;
    double ring = 0;
    if (delta > 0) {
      ring = std::ceil(max_step * sigma_max / sigma_min) + 2.0;
      const double span = (sources.back().value - sources.front().value) / delta;
      buckets = ring <= static_cast<double>(kMaxRingBuckets) && std::isfinite(span) && span < 4e15;
    }
    if (buckets)
      solve_buckets(g, dist, ws.tag, ws.settled, sources, delta, static_cast<std::int64_t>(ring), threads, poll);
    else
      solve_heap(g, dist, sources, poll);
  }

  for (int i = 0; i < dims.x; ++i)
    for (int j = 0; j < dims.y; ++j)
      for (int k = 0; k < dims.z; ++k) {
        std::size_t v = (static_cast<std::size_t>(i) * dims.y + j) * dims.z + k;
        float d = dist[g.index(i + 1, j + 1, k + 1)];
        out[v * channels + c] = d <= cutoff ? d : kInfF;
      }
}

}  // namespace

void validate_connectivity(int connectivity) {
  if (connectivity != 6 && connectivity != 18 && connectivity != 26)
    throw InvalidArgument("connectivity must be 6, 18 or 26, got " + std::to_string(connectivity));
}

void validate_path_inputs(const glm::ivec3& dims, int channels, const float* sigma, const float* seeds,
                          double voxel_size, const PathParams& params) {
  if (dims.x < 1 || dims.y < 1 || dims.z < 1) throw InvalidArgument("grid dimensions must be >= 1");
  if (channels < 1) throw InvalidArgument("channels must be >= 1");
  validate_connectivity(params.connectivity);
  if (!std::isfinite(voxel_size) || voxel_size <= 0) throw InvalidArgument("voxel_size must be finite and > 0");
  if (std::isnan(params.cutoff)) throw InvalidArgument("cutoff must not be NaN");
  if (!sigma || !seeds) throw InvalidArgument("sigma and seeds must not be null");
  const std::size_t n = static_cast<std::size_t>(dims.x) * dims.y * dims.z * channels;
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(sigma[i]) || sigma[i] < 0.f)
      throw InvalidArgument("sigma must be finite and >= 0; element " + std::to_string(i) + " is " +
                            std::to_string(sigma[i]));
    if (std::isnan(seeds[i]) || seeds[i] == -kInfF)
      throw InvalidArgument("seeds must be finite or +inf; element " + std::to_string(i) + " is " +
                            std::to_string(seeds[i]));
  }
}

void shortest_paths(const glm::ivec3& dims, int channels, const float* sigma, const float* seeds,
                    const std::uint8_t* mask, double voxel_size, const PathParams& params, float* out,
                    Interrupter* interrupter) {
  // Padded indices must fit the 32-bit queue entries (checked first: no pass over a grid refused).
  if (double(dims.x + 2) * double(dims.y + 2) * double(dims.z + 2) >= 2147483647.0)
    throw BudgetExceeded("grid too large for the solver: over 2^31 voxels");
  validate_path_inputs(dims, channels, sigma, seeds, voxel_size, params);
  solve_shortest_paths(dims, channels, sigma, seeds, mask, voxel_size, params, out, interrupter);
}

void solve_shortest_paths(const glm::ivec3& dims, int channels, const float* sigma, const float* seeds,
                          const std::uint8_t* mask, double voxel_size, const PathParams& params, float* out,
                          Interrupter* interrupter, std::vector<PathScratch>* scratch) {
  if (double(dims.x + 2) * double(dims.y + 2) * double(dims.z + 2) >= 2147483647.0)
    throw BudgetExceeded("grid too large for the solver: over 2^31 voxels");
  const std::size_t count = static_cast<std::size_t>(dims.x) * dims.y * dims.z;
  const int requested = clamp_threads(params.threads);
  // Per channel solved at once: the padded cost, distance and tag arrays (4 bytes each per padded
  // voxel, plus the settled flags of the heap fallback and its entries, about 16 bytes a voxel).
  const double padded = double(dims.x + 2) * double(dims.y + 2) * double(dims.z + 2);
  const int at_once = std::min(channels, std::max(1, requested > 0 ? requested : omp_get_max_threads()));
  check_budget(padded * 28.0 * at_once, params.memory_budget, "shortest_paths");
  RegionGuard guard(interrupter);
  // Parallelism, measured on the project's 2-core machine (bench/results.md): channels are
  // independent problems and run side by side, one thread each, with no shared writes. Relaxing
  // one bucket with several threads (atomic minimum per voxel, a barrier per bucket) was slower
  // than one thread at 64^3 and 128^3, so it is used only when asked for with params.threads >= 2
  // on a single channel. Every result is exact either way: nothing depends on the thread count.
  const int available = std::max(1, requested > 0 ? requested : omp_get_max_threads());
  const int across = std::min(available, channels);
  const int within = channels == 1 && requested >= 2 ? requested : 1;
  if (scratch && static_cast<int>(scratch->size()) < across) scratch->resize(static_cast<std::size_t>(across));
#pragma omp parallel for num_threads(across) schedule(dynamic, 1)
  for (int c = 0; c < channels; ++c) {
    const int t = omp_get_thread_num();
    guard.run([&] {
      Poller poll{&guard, count * static_cast<std::size_t>(channels)};
      poll.is_caller = t == 0;  // thread 0 of the team is the calling thread
      if (scratch) {
        solve_channel((*scratch)[t].impl(), dims, channels, c, sigma, seeds, mask, voxel_size, params, within, out,
                      poll);
      } else {
        WorkspaceLease lease;
        solve_channel(lease.get(), dims, channels, c, sigma, seeds, mask, voxel_size, params, within, out, poll);
      }
    });
  }
  guard.rethrow();
}

}  // namespace lucent
