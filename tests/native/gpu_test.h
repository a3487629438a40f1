// What every GPU test file shares: LUCENT_GPU=off (or 0) skips the GPU tests; otherwise a missing or
// broken context fails them (the GLSL path is part of make test on llvmpipe).
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include "lucent/gpu.h"

namespace lucent::testing {

inline bool gpu_disabled() {
  const char* e = std::getenv("LUCENT_GPU");
  return e && (std::string(e) == "off" || std::string(e) == "0");
}

}  // namespace lucent::testing

#define REQUIRE_GPU()                                                        \
  do {                                                                       \
    if (::lucent::testing::gpu_disabled()) GTEST_SKIP() << "LUCENT_GPU=off"; \
    ASSERT_NO_THROW(::lucent::gpu::device_info());                           \
  } while (0)
