// The framed answer of the isolated VDB reader (reader/vdb_reader.cpp) to its parent (vdb_read.cpp).
//
// The parent keeps one reader started ahead of need (a spare: loading OpenVDB's libraries takes
// about 80 ms, ten times a small read). A reader loads, then waits on fd 0 for one request:
//   uint32 kMagic, uint8 mode (0 list, 1 read), string path, string name, double max_bytes,
//   double seconds
// and answers on kAnswerFd: kMagic at once (it is alive), then a Status and a message, then, for
// kOk, the payload. It serves one request and exits; end of file on fd 0 (the parent went away)
// ends it quietly. Every field is fixed-size in the machine's byte order; a string is a uint64 length
// and its bytes. The payloads:
//   list: uint64 n, then n x (string name, string value_type, int32 channels)
//   read: string name, int32 channels, int32 dims[3], double index_to_local[16] (column-major),
//         float background, then dims.x*dims.y*dims.z*channels floats in grid.h order.
#pragma once

#include <cstdint>

// Both sides size their limits by it: under ASan the reader takes no address-space limit (shadow
// memory) and the parent gives instrumented parsing a longer deadline.
#if defined(__SANITIZE_ADDRESS__)
#define LUCENT_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define LUCENT_ASAN 1
#endif
#endif

namespace lucent::io::vdb_reader {

enum Status : std::int32_t { kOk = 0, kInvalid = 1, kBudget = 2, kIo = 3, kNoMemory = 4 };
constexpr std::uint32_t kMagic = 0x4c564442;  // "LVDB"
constexpr int kAnswerFd = 3;                  // fd 0 is the request, 1 and 2 the parent's log
constexpr std::uint64_t kMaxRequestString = 1 << 20;
constexpr const char* kExecutable = "lucent_vdb_reader";

// The reader's memory allowance over what it has mapped once loaded (its RLIMIT_AS, outside ASan).
inline double memory_allowance(double max_bytes) { return 512.0 * 1048576.0 + 2.0 * max_bytes; }

}  // namespace lucent::io::vdb_reader
