// validate_light: the checks every light passes before any stage uses it.
#include "lucent/lights.h"

#include <cmath>
#include <string>

#include "lucent/errors.h"

namespace lucent {

namespace {

bool finite3(const glm::dvec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

const char* type_name(LightType t) {
  switch (t) {
    case LightType::Sun: return "sun";
    case LightType::Point: return "point";
    case LightType::Spot: return "spot";
    case LightType::Area: return "area";
  }
  return "unknown";
}

}  // namespace

void validate_light(const Light& light) {
  const std::string who = std::string(type_name(light.type)) + " light: ";
  auto fail = [&](const std::string& what) { throw InvalidArgument(who + what); };
  if (light.type != LightType::Sun && light.type != LightType::Point && light.type != LightType::Spot &&
      light.type != LightType::Area)
    throw InvalidArgument("light: unknown type");
  if (!finite3(light.position)) fail("position must be finite");
  if (!finite3(light.direction)) fail("direction must be finite");
  if (!finite3(light.color)) fail("color must be finite");
  if (light.color.x < 0 || light.color.y < 0 || light.color.z < 0) fail("color must be >= 0");
  if (!std::isfinite(light.strength) || light.strength < 0) fail("strength must be finite and >= 0");
  // A direction is needed by sun, spot (axis) and area (normal); a point light ignores it, but a
  // zero or denormal-length vector there is still a caller bug we report rather than normalize.
  double len = glm::length(light.direction);
  if (light.type != LightType::Point && !(len > 1e-12)) fail("direction must have a non-zero length");
  if (light.type == LightType::Spot) {
    if (!std::isfinite(light.spot_angle) || !(light.spot_angle > 0.0) || light.spot_angle > M_PI + 1e-12)
      fail("spot_angle (the full cone angle) must be in (0, pi] radians");
    if (!std::isfinite(light.spot_blend) || light.spot_blend < 0.0 || light.spot_blend > 1.0)
      fail("spot_blend must be in [0, 1]");
  }
  if (light.type == LightType::Area) {
    if (!finite3(light.area_u) || !finite3(light.area_v)) fail("area_u and area_v must be finite");
    if (!(glm::length(light.area_u) > 0.0) || !(glm::length(light.area_v) > 0.0))
      fail("area_u and area_v (half-extents) must be non-zero");
    if (light.area_samples < 1 || light.area_samples > 64) fail("area_samples must be in [1, 64]");
  }
}

}  // namespace lucent
