// Lights in the engine's radiometric units. The add-on converts Blender's settings to these; the
// conversion is documented in docs/lights.md.
#pragma once

#include <vector>

#include <glm/glm.hpp>

namespace lucent {

enum class LightType { Sun, Point, Spot, Area };

struct Light {
  LightType type = LightType::Sun;
  glm::dvec3 position{0.0};              // point, spot, area centre; world space, metres
  glm::dvec3 direction{0.0, 0.0, -1.0};  // unit; the direction light travels (sun, spot axis, area normal)
  glm::dvec3 color{1.0};                 // linear RGB multiplier of strength
  // Sun: irradiance on a plane normal to direction, W/m^2.
  // Point, spot: radiant intensity, W/sr (a point light of power P has P / (4 pi)); a spot's is
  // that on its axis, falling off as cos(angle to the axis) times the blend (as in Cycles 3.x).
  // Area: radiant intensity along the normal, W/sr; it falls off as cos(theta) (power P gives P / pi).
  double strength = 1.0;
  double spot_angle = 3.14159265358979;  // spot: full cone angle, radians
  double spot_blend = 0.0;               // spot: [0,1], the smoothstep width of the cone's edge
  glm::dvec3 area_u{0.0}, area_v{0.0};   // area: half-extent vectors of the rectangle, metres
  int area_samples = 4;                  // area: point samples per axis (samples^2 in all)
};

// Throws InvalidArgument for non-finite values, a zero direction, negative strength or bad cones.
void validate_light(const Light& light);

}  // namespace lucent
