// Small geometric types shared by the core: a camera seen through its view plane, and a polyline
// with a parameter per sample.
//
// Coordinate spaces are named by suffix: _ws world, _as armature (the armature object's space),
// _cs camera (Blender's: the camera looks down -Z, +Y up), _vp view plane (see Camera), _bs bone
// rest space.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <vector>

namespace sts {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Mat4 = Eigen::Matrix4d;
using Quat = Eigen::Quaterniond;
using Points2 = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;
using Points3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

// A camera at one frame. View-plane coordinates (_vp) are what the camera's image shows, up to a
// 2D similarity that does not matter here (lens, sensor, shift and resolution are left out):
// perspective: (x / -z, y / -z) of the camera-space point; orthographic: (x, y).
struct Camera {
  Mat4 world_from_camera = Mat4::Identity();  // rigid: Blender's camera matrix_world, normalised
  bool orthographic = false;

  // Throws std::invalid_argument when the point lies in the camera's plane (perspective).
  Vec2 project_vp(const Vec3& point_ws) const;
  // Depth of a point in front of the camera: -z in camera space.
  double depth(const Vec3& point_ws) const;
  // The world-space ray of points that project to point_vp: origin and (unit) direction.
  void ray_ws(const Vec2& point_vp, Vec3* origin_ws, Vec3* direction_ws) const;
  // The point that projects to point_vp at the given depth.
  Vec3 unproject_ws(const Vec2& point_vp, double depth) const;
};

// A planar polyline with a non-decreasing parameter per sample: c(u) for u in [u_0, u_{N-1}],
// piecewise linear between samples (the paper's C B(u) with piecewise-linear bases).
class Polyline2 {
 public:
  Polyline2() = default;
  // points: #N by 2; u: #N non-decreasing values. Throws std::invalid_argument otherwise.
  Polyline2(Points2 points, Eigen::VectorXd u);

  Vec2 at(double u) const;  // clamped to the parameter range; throws std::invalid_argument for NaN
  // at() for #K non-decreasing parameters in one walk along the polyline (#K by 2 out).
  Points2 at_increasing(const Eigen::VectorXd& u) const;
  double length() const;    // arc length
  Eigen::Index size() const { return points_.rows(); }
  const Points2& points() const { return points_; }
  const Eigen::VectorXd& parameters() const { return u_; }

 private:
  Points2 points_;
  Eigen::VectorXd u_;
};

// A C1 curve through every sample of a polyline, as a denser polyline with its parameter
// (what a line of action follows instead of the drawn polyline, whose corner at every sample would
// make the joints turn at every sample).
//  - Geometry: each segment between two samples becomes a centripetal Catmull-Rom piece (no cusp
//    or self-intersection within a segment, no loop-like overshoot), cut into straight pieces that
//    each turn by about max_turn radians or less; a segment whose ends turn less stays one piece.
//    The tangent is continuous at every interior sample except at corners: at a corner (and at the
//    stroke's ends) each side leaves along its own segment, so the polyline's corner stays.
//  - Long segments between short ones (what a drawing tool's simplification leaves of a straight
//    run: Blender 5.2 keeps 60 of 301 pointer moves): the curve turns within the shorter of the two
//    segments at each sample and runs straight along the long one's chord beyond. Where a segment is
//    more than twice that length and its plain piece would stray from its chord by more than 0.05%
//    of the stroke's length, a point on its chord at that distance from the sample stands in for
//    its far end as the sample's neighbour, so the curve stays on the stored points' polyline as
//    closely as on a dense drawing's (a densely sampled stroke keeps its plain curve).
//  - Parameter: u along the curve is a monotone cubic of arc length (Fritsch-Carlson slopes)
//    through every sample's u: it never decreases, and its rate along the curve has no jumps at
//    the samples (a speed without a jump at every sample).
//  - Samples that coincide (a pause) stay as they are, as samples: the curve passes them with
//    the tangent of the distinct samples around them; the time of the pause is kept.
//  - Sharp turns are corners too: a C1 curve through a sample where the polyline turns by nearly
//    pi (the pen going back the way it came) must make a hairpin much tighter than its segments
//    there, and turns nearly pi within a tiny piece: it doubles back. So every sample (or run of
//    coincident samples) where the polyline turns by more than corner_turn is a corner. The default,
//    kSharpTurn = 2 rad (115 deg), is well above the largest turn at a sample of the recorded
//    strokes away from their cusps (0.4 rad; 1.2 rad at hops2's cusp). corner_turn >= pi: only the
//    given corners.
// corners: sample indices (in any order; out of range ignored). max_turn > 0, corner_turn > 0.
// Throws std::invalid_argument for max_turn <= 0 or corner_turn <= 0.
inline constexpr double kSharpTurn = 2.0;
Polyline2 smooth_polyline(const Polyline2& polyline, const std::vector<Eigen::Index>& corners = {},
                          double max_turn = 0.01, double corner_turn = kSharpTurn);

// The samples of a polyline where it turns by more than min_turn radians (between the distinct
// samples before and after; every sample of a run of coincident ones), in order.
std::vector<Eigen::Index> sharp_turns(const Polyline2& polyline, double min_turn = kSharpTurn);

// Blender's Quaternion.make_compatible: the sign of q that is nearer to reference.
inline Quat compatible(const Quat& q, const Quat& reference) {
  return q.dot(reference) < 0.0 ? Quat(-q.w(), -q.x(), -q.y(), -q.z()) : q;
}

}  // namespace sts
