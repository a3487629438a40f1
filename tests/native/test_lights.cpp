#include "lucent/lights.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "lucent/errors.h"

namespace lucent {

TEST(Lights, DefaultsAreValid) {
  for (LightType t : {LightType::Sun, LightType::Point, LightType::Spot, LightType::Area}) {
    Light l;
    l.type = t;
    l.area_u = {0.5, 0, 0};
    l.area_v = {0, 0.5, 0};
    EXPECT_NO_THROW(validate_light(l)) << int(t);
  }
}

TEST(Lights, RejectsBadValuesWithMessages) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto bad = [](Light l, const char* needle) {
    try {
      validate_light(l);
      ADD_FAILURE() << "accepted a light that should fail with '" << needle << "'";
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  Light sun;
  Light l = sun;
  l.direction = {0, 0, 0};
  bad(l, "direction");
  l = sun;
  l.direction = {nan, 0, 1};
  bad(l, "direction");
  l = sun;
  l.position = {0, INFINITY, 0};
  bad(l, "position");
  l = sun;
  l.strength = -1;
  bad(l, "strength");
  l = sun;
  l.strength = nan;
  bad(l, "strength");
  l = sun;
  l.color = {1, -0.5, 1};
  bad(l, "color");
  Light spot;
  spot.type = LightType::Spot;
  l = spot;
  l.spot_angle = 0;
  bad(l, "spot_angle");
  l = spot;
  l.spot_angle = 4.0;
  bad(l, "spot_angle");
  l = spot;
  l.spot_blend = 1.5;
  bad(l, "spot_blend");
  l = spot;
  l.spot_blend = -0.1;
  bad(l, "spot_blend");
  Light area;
  area.type = LightType::Area;
  area.area_u = {1, 0, 0};
  area.area_v = {0, 1, 0};
  l = area;
  l.area_samples = 0;
  bad(l, "area_samples");
  l = area;
  l.area_u = {0, 0, 0};
  bad(l, "area_u");
  // A point light has no axis: a zero direction is fine there.
  Light point;
  point.type = LightType::Point;
  point.direction = {0, 0, 0};
  EXPECT_NO_THROW(validate_light(point));
}

}  // namespace lucent
