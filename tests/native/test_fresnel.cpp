#include "lucent/fresnel.h"

#include <gtest/gtest.h>

#include <cmath>

namespace lucent {

TEST(Fresnel, NormalIncidenceMatchesClosedForm) {
  for (double eta : {1.0, 1.33, 1.4, 1.5, 2.4}) {
    double r0 = std::pow((eta - 1) / (eta + 1), 2);
    EXPECT_NEAR(fresnel_transmittance(eta, 1.0), 1.0 - r0, 1e-12) << "eta " << eta;
  }
}

TEST(Fresnel, GrazingTransmitsNothingAndIsMonotonic) {
  EXPECT_NEAR(fresnel_transmittance(1.4, 0.0), 0.0, 1e-12);
  double prev = 0.0;
  for (int i = 1; i <= 100; ++i) {
    double t = fresnel_transmittance(1.4, i / 100.0);
    EXPECT_GE(t, prev - 1e-12) << "cos " << i / 100.0;
    prev = t;
  }
}

TEST(Fresnel, DiffuseTransmittanceMatchesEganHilgeman) {
  // F_dr(1.4) = -1.440/1.96 + 0.710/1.4 + 0.668 + 0.0636*1.4 = 0.529489
  EXPECT_NEAR(diffuse_transmittance(1.4), 1.0 - 0.529489, 1e-6);
  EXPECT_GT(diffuse_transmittance(1.3), diffuse_transmittance(1.6));
}

}  // namespace lucent
