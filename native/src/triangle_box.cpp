#include "lucent/triangle_box.h"

namespace lucent {

bool triangle_box_overlap(const glm::dvec3& centre, const glm::dvec3& h, const glm::dvec3& a, const glm::dvec3& b,
                          const glm::dvec3& c) {
  const glm::dvec3 v[3] = {a - centre, b - centre, c - centre};
  // Box normals: the triangle's bounding box against the box.
  for (int k = 0; k < 3; ++k) {
    double lo = std::min({v[0][k], v[1][k], v[2][k]}), hi = std::max({v[0][k], v[1][k], v[2][k]});
    if (lo > h[k] || hi < -h[k]) return false;
  }
  // Triangle normal.
  glm::dvec3 n = glm::cross(v[1] - v[0], v[2] - v[0]);
  double r = h.x * std::abs(n.x) + h.y * std::abs(n.y) + h.z * std::abs(n.z);
  if (std::abs(glm::dot(n, v[0])) > r) return false;
  // Nine edge x box-axis directions; a zero axis (edge parallel to the box axis) separates nothing.
  for (int i = 0; i < 3; ++i) {
    glm::dvec3 e = v[(i + 1) % 3] - v[i];
    for (int k = 0; k < 3; ++k) {
      glm::dvec3 unit(0.0);
      unit[k] = 1.0;
      glm::dvec3 axis = glm::cross(unit, e);
      double p0 = glm::dot(axis, v[0]), p1 = glm::dot(axis, v[1]), p2 = glm::dot(axis, v[2]);
      double rad = h.x * std::abs(axis.x) + h.y * std::abs(axis.y) + h.z * std::abs(axis.z);
      if (std::min({p0, p1, p2}) > rad || std::max({p0, p1, p2}) < -rad) return false;
    }
  }
  return true;
}

}  // namespace lucent
