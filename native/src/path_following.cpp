#include "spacetime_sketch/path_following.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace sts {

PathFollowing::PathFollowing(Polyline2 stroke_vp, double body_ratio)
    : stroke_vp_(std::move(stroke_vp)), b_(body_ratio) {
  if (!(b_ > 0.0 && b_ < 1.0)) throw std::invalid_argument("the body length ratio b must lie in (0, 1)");
}

double body_ratio(const Points2& body_vp, const Polyline2& stroke_vp) {
  double body = 0.0;
  for (Eigen::Index j = 1; j < body_vp.rows(); ++j) body += (body_vp.row(j) - body_vp.row(j - 1)).norm();
  const double stroke = stroke_vp.length();
  if (!(stroke > 0.0)) throw std::invalid_argument("the stroke has no length as the camera sees it");
  if (!(body > 1e-9 * stroke)) {
    throw std::invalid_argument("the body line projects to a point: the camera looks along it");
  }
  const double b = body / stroke;
  if (!(b < 1.0)) {
    std::ostringstream msg;
    msg.precision(3);
    msg << "the stroke is shorter than the body line as the camera sees it (body " << body << ", stroke "
        << stroke << " in view-plane units): draw a longer stroke";
    throw std::invalid_argument(msg.str());
  }
  return b;
}

}  // namespace sts
