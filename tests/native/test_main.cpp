// The test binary's main (instead of gtest_main): with LUCENT_FPE_TESTS (ON in the default build,
// which CI runs) every test runs with invalid, divide-by-zero and overflow traps enabled, so a NaN
// or an Inf is a SIGFPE where it is made (libigl's house rule). Threads started later (OpenMP,
// the GL worker and llvmpipe's threads) inherit the floating-point environment of the thread that
// creates them. No third-party call (OpenVDB, OpenEXR, the GL driver) trapped in these tests; one
// that raises the flags legitimately would run between fedisableexcept and feenableexcept in its
// test, with a comment saying why.
#include <gtest/gtest.h>
#include <omp.h>

#include <cfenv>
#include <csignal>

#ifdef LUCENT_FPE_TESTS
namespace {
// Globals, so the compiler can neither fold the division nor hand the region a copy of the zero.
volatile double g_zero = 0.0;
volatile double g_sink = 0.0;

// (a function of its own: a pragma cannot sit inside the EXPECT_EXIT macro's argument)
void divide_by_zero_on_a_worker_thread() {
#pragma omp parallel num_threads(2)
  if (omp_get_thread_num() == 1) g_sink = 1.0 / g_zero;
  std::exit(0);
}
}  // namespace

TEST(FloatingPointTraps, AreLiveInTheseTests) {
  // A child process that divides by zero dies with SIGFPE: the traps are on, not just requested.
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(
      {
        volatile double zero = 0.0;
        volatile double x = 1.0 / zero;
        (void)x;
        std::exit(0);
      },
      testing::KilledBySignal(SIGFPE), "");
  EXPECT_EXIT(
      {
        volatile double big = 1e308;
        volatile double x = big * 10.0;
        (void)x;
        std::exit(0);
      },
      testing::KilledBySignal(SIGFPE), "");
  // OpenMP's worker threads inherit the traps (the core's parallel loops are checked too).
  EXPECT_EXIT(divide_by_zero_on_a_worker_thread(), testing::KilledBySignal(SIGFPE), "");
  EXPECT_EQ(fegetexcept(), FE_INVALID | FE_DIVBYZERO | FE_OVERFLOW);
}
#endif

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
#ifdef LUCENT_FPE_TESTS
  feenableexcept(FE_INVALID | FE_DIVBYZERO | FE_OVERFLOW);
#endif
  return RUN_ALL_TESTS();
}
