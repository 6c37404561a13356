// Path following from one space-time curve (paper Sec. 4.2; notes §3).
#pragma once

#include "spacetime_sketch/geometry.hpp"

namespace sts {

// The dynamic line of action x(s, t) of a stroke read as a space-time curve: a window of width b
// in the stroke's parameter space slides from the stroke's start (t = 0) to its end (t = 1).
// [R] w(s, t) = (1 - b) t + b s and x(s, t) = c(w(s, t)): the copy of the paper names the sliding
// window but cuts its formula; this is the reconstruction of the notes (§3).
class PathFollowing {
 public:
  // stroke_vp: the stroke in view-plane coordinates with its parameter U in [0, 1];
  // body_ratio: b in (0, 1).
  PathFollowing(Polyline2 stroke_vp, double body_ratio);

  static double window(double s, double t, double body_ratio) {
    return (1.0 - body_ratio) * t + body_ratio * s;
  }
  Vec2 at(double s, double t) const { return stroke_vp_.at(window(s, t, b_)); }
  double body_ratio() const { return b_; }
  const Polyline2& stroke() const { return stroke_vp_; }
  void set_stroke(Polyline2 stroke_vp) { stroke_vp_ = std::move(stroke_vp); }

 private:
  Polyline2 stroke_vp_;
  double b_;
};

// The paper's eq. 6: b = (projected rest length of the body line) / (length of the stroke), both
// in the view plane. body_vp: #J by 2 projected joints of the body line in its rest pose.
// Throws std::invalid_argument when b is not in (0, 1): a body that projects to a point, or one
// longer than the stroke, cannot follow it.
double body_ratio(const Points2& body_vp, const Polyline2& stroke_vp);

}  // namespace sts
