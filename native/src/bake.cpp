#include "spacetime_sketch/bake.hpp"

#include "spacetime_sketch/parallel.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <optional>
#include <numbers>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <string>

namespace sts {

namespace {

Points2 project_all(const Camera& camera, const Points3& points_ws) {
  Points2 out(points_ws.rows(), 2);
  for (Eigen::Index j = 0; j < points_ws.rows(); ++j) out.row(j) = camera.project_vp(points_ws.row(j).transpose()).transpose();
  return out;
}

// The armature's transform at each frame: one for all, or one per frame.
std::vector<Mat4> armature_per_frame(const Mat4& single, const std::vector<Mat4>& per_frame,
                                     const std::vector<Camera>& cameras) {
  if (cameras.empty()) throw std::invalid_argument("no frames to bake (no camera per frame)");
  if (!per_frame.empty() && per_frame.size() != cameras.size()) {
    throw std::invalid_argument("one armature transform per frame is needed");
  }
  std::vector<Mat4> out = per_frame.empty() ? std::vector<Mat4>(cameras.size(), single) : per_frame;
  for (const Mat4& m : out) {
    if (!m.allFinite() || std::abs(m.topLeftCorner<3, 3>().determinant()) < 1e-15) {
      throw std::invalid_argument("the armature's transform is degenerate (zero scale)");
    }
  }
  return out;
}

// Continuous quaternions over a bake's frames (channels: F by 10 n): each the sign nearer the
// previous frame's (q and -q are one rotation).
void continuous_quaternions(int n, Channels* channels) {
  for (Eigen::Index f = 1; f < channels->rows(); ++f) {
    double* row = channels->row(f).data();
    const double* before = channels->row(f - 1).data();
    for (int i = 0; i < n; ++i, row += 10, before += 10) {
      const double dot = row[0] * before[0] + row[1] * before[1] + row[2] * before[2] + row[3] * before[3];
      if (dot < 0.0) {
        for (int k = 0; k < 4; ++k) row[k] = -row[k];
      }
    }
  }
}

// The length of a polyline (#N by 2).
double length_of(const Points2& p) {
  double length = 0.0;
  for (Eigen::Index j = 1; j < p.rows(); ++j) length += (p.row(j) - p.row(j - 1)).norm();
  return length;
}

// Sizes the per-frame arrays of out for every frame of the range (F frames), before solve_frames.
void start_frames(const ChainRest& chain, Eigen::Index frames, BakeResult* out) {
  const auto joints = static_cast<Eigen::Index>(chain.joint_refs().size());
  out->joint_parameters = chain.joint_parameters();
  out->channels.resize(frames, 10 * chain.bone_count());
  out->joints_as.resize(frames, 3 * joints);
  out->targets_vp.resize(frames, 2 * joints);
  out->fallbacks = out->out_of_reach = 0;
}

// Solves the chain at frames [first, last) of the range against the targets the line gives,
// filling those rows of out's per-frame arrays (start_frames sized them). The frames are cut into
// chunks solved in parallel: make_line() gives each chunk its own line, a callable line(f, t)
// returning the #J view-plane targets at frame f (time t), called for the chunk's frames in order.
// Each frame is worked out on its own: the result depends neither on the threads nor on how the
// range is cut into calls (a bake solves it in one, or in steps). The quaternions are made
// continuous from frame to frame once every frame is solved (continuous_quaternions). An error is
// the one the first failing frame throws, as if the frames were solved in order.
template <typename MakeLine>
void solve_frames(const ChainRest& chain, const std::vector<Mat4>& world_from_armature,
                  const std::vector<Camera>& cameras, const MakeLine& make_line, BakeResult* out,
                  const std::vector<Mat4>& parent_per_frame, Eigen::Index first, Eigen::Index last) {
  const ChainSolver solver(chain);
  const int n = chain.bone_count();
  const auto joints = static_cast<int>(solver.joint_refs().size());
  const auto frames = static_cast<Eigen::Index>(cameras.size());
  // Enough work per chunk to outweigh waking a worker (about 30 us).
  const int min_chunk = std::max(1, 2000 / std::max(1, n));
  const auto count = static_cast<size_t>(last - first);
  std::vector<int> fallbacks(count, 0), out_of_reach(count, 0);  // (per frame of [first, last))
  parallel_chunks(static_cast<int>(last - first), min_chunk, [&](int chunk_begin, int chunk_end) {
    const int begin = static_cast<int>(first) + chunk_begin, end = static_cast<int>(first) + chunk_end;
    auto line = make_line();
    ChainPose pose;  // reused from frame to frame (no allocation per frame)
    // (a moving parent: this chunk's own solver, its parent transform worked out per frame)
    std::optional<ChainSolver> moving;
    if (!parent_per_frame.empty()) moving.emplace(solver);
    for (int f = begin; f < end; ++f) {
      const double t = frames > 1 ? double(f) / double(frames - 1) : 0.0;
      const Points2 targets = line(f, t);
      if (!targets.allFinite()) throw std::invalid_argument("the line of action is not finite at a frame");
      out->targets_vp.row(f) = Eigen::Map<const Eigen::RowVectorXd>(targets.data(), 2 * joints);
      if (parent_per_frame.empty()) {
        solver.solve(world_from_armature[static_cast<size_t>(f)], cameras[static_cast<size_t>(f)], targets, &pose, false);
      } else {
        moving->set_root_parent_pose(parent_per_frame[static_cast<size_t>(f)]);
        moving->solve(world_from_armature[static_cast<size_t>(f)], cameras[static_cast<size_t>(f)], targets, &pose,
                      false);
      }
      fallbacks[static_cast<size_t>(f - first)] = pose.fallbacks;
      out_of_reach[static_cast<size_t>(f - first)] = pose.out_of_reach;
      double* row = out->channels.row(f).data();
      for (int i = 0; i < n; ++i, row += 10) {
        const Quat& q = pose.rotation[static_cast<size_t>(i)];
        const Vec3& s = pose.scale[static_cast<size_t>(i)];
        const Vec3& l = pose.location[static_cast<size_t>(i)];
        row[0] = q.w(), row[1] = q.x(), row[2] = q.y(), row[3] = q.z();
        row[4] = s.x(), row[5] = s.y(), row[6] = s.z();
        row[7] = l.x(), row[8] = l.y(), row[9] = l.z();
      }
      out->joints_as.row(f) = Eigen::Map<const Eigen::RowVectorXd>(pose.joints_as.data(), 3 * joints);
    }
  });
  for (size_t k = 0; k < count; ++k) {
    out->fallbacks += fallbacks[k];
    out->out_of_reach += out_of_reach[k];
  }
}

}  // namespace

std::vector<Eigen::Index> line_corners(const Polyline2& drawn_vp, const StrokeFeatures& features) {
  std::vector<Eigen::Index> corners = sharp_turns(drawn_vp);
  for (const Cusp& cusp : features.cusps) corners.push_back(cusp.sample);
  std::sort(corners.begin(), corners.end());
  corners.erase(std::unique(corners.begin(), corners.end()), corners.end());
  return corners;
}

Polyline2 followed_line(const Polyline2& stroke_vp, const std::vector<Eigen::Index>& corners) {
  return smooth_polyline(stroke_vp, corners, 0.01, std::numbers::pi);
}

namespace {

// A fresh result holding storage's per-frame matrices (to be resized: kept when the size fits).
BakeResult reuse(BakeResult&& storage) {
  BakeResult out;
  out.channels = std::move(storage.channels);
  out.joints_as = std::move(storage.joints_as);
  out.targets_vp = std::move(storage.targets_vp);
  return out;
}

}  // namespace

namespace {

bool same_view(const Camera& a, const Camera& b) {
  return a.orthographic == b.orthographic && a.world_from_camera.isApprox(b.world_from_camera, 0.0);
}

// The distance from p to the polyline (#N >= 1 points).
double distance_to(const Points2& polyline, const Vec2& p) {
  double best = (p - polyline.row(0).transpose()).norm();
  for (Eigen::Index k = 0; k + 1 < polyline.rows(); ++k) {
    const Vec2 a = polyline.row(k).transpose(), d = (polyline.row(k + 1) - polyline.row(k)).transpose();
    const double x = d.squaredNorm() > 0.0 ? std::clamp((p - a).dot(d) / d.squaredNorm(), 0.0, 1.0) : 0.0;
    best = std::min(best, (p - a - x * d).norm());
  }
  return best;
}

// [R] Over-sketching on a space-time curve (paper Sec. 5.1: "the point u* of the STC closest to the
// new stroke gives its time t*"): u* is the parameter of the followed line's sample nearest to the
// key (where the key crosses the line, the crossing nearest to the key's middle), and t* the time
// the body's middle passes it (time_at_parameter).
double nearest_time_on_curve(const Polyline2& line_vp, double body_ratio, const Points2& key_vp) {
  const Vec2 middle = points_at_fractions(key_vp, Eigen::VectorXd::Constant(1, 0.5)).row(0).transpose();
  double extent = 0.0;
  for (Eigen::Index k = 0; k + 1 < key_vp.rows(); ++k) extent += (key_vp.row(k + 1) - key_vp.row(k)).norm();
  Eigen::VectorXd d(line_vp.size());
  for (Eigen::Index j = 0; j < line_vp.size(); ++j) d(j) = distance_to(key_vp, line_vp.points().row(j).transpose());
  const double nearest = d.minCoeff(), tie = nearest + 1e-9 * std::max(extent, 1e-300);
  Eigen::Index best = -1;
  double best_middle = std::numeric_limits<double>::infinity();
  for (Eigen::Index j = 0; j < line_vp.size(); ++j) {
    if (d(j) > tie) continue;
    const double m = (line_vp.points().row(j).transpose() - middle).norm();
    if (m < best_middle) best_middle = m, best = j;
  }
  return time_at_parameter(line_vp.parameters()(best), body_ratio);
}

// Whether a key line's points start nearer the other end of `line` (2 points: its ends).
bool drawn_reversed(const Points2& key, const Points2& line_ends) {
  const Vec2 first = key.row(0).transpose(), last = key.row(key.rows() - 1).transpose();
  const Vec2 a = line_ends.row(0).transpose(), b = line_ends.row(line_ends.rows() - 1).transpose();
  return (first - b).norm() + (last - a).norm() < (first - a).norm() + (last - b).norm();
}

std::string key_name(size_t layer, size_t key) {
  std::ostringstream msg;
  msg << "key " << key + 1 << " of layer " << layer + 1;
  return msg.str();
}

// Cubic Hermite through (x_k, y_k), x increasing, Catmull-Rom tangents (one-sided at the ends),
// held beyond the first and last: what key lines use over time (paper eq. 3).
double hermite(const std::vector<double>& x, const std::vector<double>& y, double at) {
  const size_t n = x.size();
  if (n == 1 || at <= x.front()) return y.front();
  if (at >= x.back()) return y.back();
  size_t k = static_cast<size_t>(std::upper_bound(x.begin(), x.end(), at) - x.begin()) - 1;
  auto slope = [&](size_t i) {
    if (i == 0) return (y[1] - y[0]) / (x[1] - x[0]);
    if (i == n - 1) return (y[n - 1] - y[n - 2]) / (x[n - 1] - x[n - 2]);
    return (y[i + 1] - y[i - 1]) / (x[i + 1] - x[i - 1]);
  };
  const double h = x[k + 1] - x[k], u = (at - x[k]) / h;
  const double h00 = (1 + 2 * u) * (1 - u) * (1 - u), h10 = u * (1 - u) * (1 - u);
  const double h01 = u * u * (3 - 2 * u), h11 = u * u * (u - 1);
  return h00 * y[k] + h10 * h * slope(k) + h01 * y[k + 1] + h11 * h * slope(k + 1);
}

// Each bone's middle as a parameter along the line: the rest head and tail located among the
// line's rest joints (nearest joint's parameter).
std::vector<double> bone_middles(const ChainRest& chain, const Eigen::VectorXd& s, std::vector<double>* along = nullptr) {
  const Points3 joints = chain.joints_as();
  auto parameter = [&](const Vec3& p) {
    Eigen::Index best = 0;
    (joints.rowwise() - p.transpose()).rowwise().squaredNorm().minCoeff(&best);
    return s(best);
  };
  std::vector<double> out;
  for (int b = 0; b < chain.bone_count(); ++b) {
    const Mat4& rest = chain.rest_as[static_cast<size_t>(b)];
    const Vec3 head = rest.topRightCorner<3, 1>();
    const Vec3 tail = (rest * Eigen::Vector4d(0.0, chain.length[static_cast<size_t>(b)], 0.0, 1.0)).head<3>();
    out.push_back(0.5 * (parameter(head) + parameter(tail)));
    // (+1: the bone runs along the line, head to tail; -1: against it, as a tail named tip first)
    if (along) along->push_back(parameter(tail) >= parameter(head) ? 1.0 : -1.0);
  }
  return out;
}

// Rolls each bone of a bake's channels about its own axis by `rolls` (per frame and bone), keeping
// every joint: a bone's basis B becomes Q B Ry(r) with Q = Off^-1 Ry(-r_parent) Off (Off: its rest
// offset from its parent in the line; Q = identity for the line's common ancestor), so its pose
// is its old pose times Ry(r). (Its scale is axisymmetric about y in every bone-stretch mode, so
// Ry commutes with it.)
void apply_rolls(const ChainRest& chain, const Eigen::MatrixXd& rolls, Channels* channels) {
  const int n = chain.bone_count();
  // Each bone's rest offset from its parent in the line (rotation as a quaternion, translation) and
  // its inverse: constant over the frames. In quaternions: B's rotation q becomes
  // q_inv . qy(-r_parent) . q_off . q . qy(r), its location l becomes Q l + (Q's translation).
  std::vector<Quat> off_q(static_cast<size_t>(n), Quat::Identity()), inv_q(static_cast<size_t>(n), Quat::Identity());
  std::vector<Vec3> off_t(static_cast<size_t>(n), Vec3::Zero()), inv_t(static_cast<size_t>(n), Vec3::Zero());
  for (int b = 0; b < n; ++b) {
    const int p = chain.parent_of(b);
    if (p < 0) continue;
    const Mat4 off = chain.rest_as[static_cast<size_t>(p)].inverse() * chain.rest_as[static_cast<size_t>(b)];
    const Mat4 inv = off.inverse();
    const auto i = static_cast<size_t>(b);
    off_q[i] = Quat(Mat3(off.topLeftCorner<3, 3>())).normalized(), off_t[i] = off.topRightCorner<3, 1>();
    inv_q[i] = Quat(Mat3(inv.topLeftCorner<3, 3>())).normalized(), inv_t[i] = inv.topRightCorner<3, 1>();
  }
  const auto about_y = [](double angle) { return Quat(std::cos(0.5 * angle), 0.0, std::sin(0.5 * angle), 0.0); };
  parallel_chunks(static_cast<int>(channels->rows()), 64, [&](int begin, int end) {
    std::vector<Quat> roll(static_cast<size_t>(n));  // (each bone's roll, once per frame: its children undo it)
    for (int f = begin; f < end; ++f) {
      for (int b = 0; b < n; ++b) roll[static_cast<size_t>(b)] = about_y(rolls(f, b));
      for (int b = 0; b < n; ++b) {
        auto c = channels->block<1, 10>(f, 10 * b);
        const Quat q(c(0), c(1), c(2), c(3));
        Quat out = q * roll[static_cast<size_t>(b)];
        const int p = chain.parent_of(b);
        if (p >= 0 && rolls(f, p) != 0.0) {
          const auto i = static_cast<size_t>(b);
          const Quat undo = inv_q[i] * roll[static_cast<size_t>(p)].conjugate();
          out = undo * off_q[i] * out;
          const Vec3 loc = undo * (off_t[i] + off_q[i] * Vec3(c(7), c(8), c(9))) + inv_t[i];
          c(7) = loc.x(), c(8) = loc.y(), c(9) = loc.z();
        }
        if (out.coeffs().dot(q.coeffs()) < 0.0) out.coeffs() *= -1.0;  // (the sign nearer the untwisted one)
        c(0) = out.w(), c(1) = out.x(), c(2) = out.y(), c(3) = out.z();
      }
    }
  });
  continuous_quaternions(n, channels);  // (continuous over the frames again)
}

// The cans' times, and at each the twist interpolated along the line at the points `s` asked:
// what stays the same over the frames (each frame then interpolates these over time only).
struct TwistAlong {
  std::vector<double> times;
  std::vector<std::vector<double>> at;  // at[k][i]: at times[k], at s_i
  TwistAlong(const std::vector<TwistCan>& cans, const std::vector<double>& s) {
    if (cans.empty()) throw std::invalid_argument("a twist needs at least one can");
    for (const TwistCan& can : cans) times.push_back(can.t);
    std::sort(times.begin(), times.end());
    times.erase(std::unique(times.begin(), times.end()), times.end());
    for (double time : times) {
      std::vector<std::pair<double, double>> along;
      for (const TwistCan& can : cans) {
        if (can.t == time) along.emplace_back(can.s, can.angle);
      }
      std::sort(along.begin(), along.end());
      std::vector<double> xs, ys;
      for (const auto& [x, y] : along) xs.push_back(x), ys.push_back(y);
      std::vector<double> values;
      for (double at_s : s) values.push_back(hermite(xs, ys, at_s));
      at.push_back(std::move(values));
    }
  }
  double operator()(size_t i, double t) const {
    std::vector<double> over_time(times.size());
    for (size_t k = 0; k < times.size(); ++k) over_time[k] = at[k][i];
    return hermite(times, over_time, t);
  }
  // The interpolation over time as weights of the times' values (it is linear in them, Catmull-Rom
  // tangents included): twist(s_i, t) = sum_k weights(t)[k] at[k][i].
  std::vector<double> weights(double t) const {
    std::vector<double> w(times.size()), unit(times.size(), 0.0);
    for (size_t k = 0; k < times.size(); ++k) {
      unit[k] = 1.0;
      w[k] = hermite(times, unit, t);
      unit[k] = 0.0;
    }
    return w;
  }
};

}  // namespace

double twist_at(const std::vector<TwistCan>& cans, double s, double t) { return TwistAlong(cans, {s})(0, t); }

namespace {

// A curve base's line of action in one view (line_vp: the followed line seen there, b: the body
// ratio): the space-time curve's, or, for a line continuing another (trail_behind > 0), the
// TrailingDloa behind it, path following throughout.
// Per frame, the frame carrying key lines drawn relative to what the line hangs from: the line's
// first joint at rest, carried by its root's parent (its pose that frame), and the parent's y axis,
// both as that frame's camera sees them: the point (#F x 2) and the axis' angle, unwrapped (#F).
void carrying_frames(const Rig& rig, const std::vector<Mat4>& world_from_armature, Points2* root_vp,
                     Eigen::VectorXd* phi) {
  const size_t frames = rig.cameras.size();
  const Vec3 first_as = rig.chain.joints_as().row(0).transpose();
  const Mat4 rest_inverse = rig.chain.root_parent_rest_as.inverse();
  double reach = 0.0;
  for (const double l : rig.chain.length) reach += l;
  reach = std::max(reach, 1e-6);
  root_vp->resize(static_cast<Eigen::Index>(frames), 2);
  phi->resize(static_cast<Eigen::Index>(frames));
  for (size_t f = 0; f < frames; ++f) {
    const Mat4& parent = rig.root_parent_pose_per_frame.empty() ? rig.chain.root_parent_pose_as
                                                                : rig.root_parent_pose_per_frame[f];
    const Vec3 at_as = (parent * rest_inverse * first_as.homogeneous()).head<3>();
    const Vec3 along_as = parent.block<3, 1>(0, 1).normalized();
    Points3 ws(2, 3);
    ws.row(0) = (world_from_armature[f] * at_as.homogeneous()).head<3>().transpose();
    ws.row(1) = (world_from_armature[f] * (at_as + 0.25 * reach * along_as).homogeneous()).head<3>().transpose();
    const Points2 vp = project_all(rig.cameras[f], ws);
    const Eigen::Index k = static_cast<Eigen::Index>(f);
    root_vp->row(k) = vp.row(0);
    const Vec2 d = (vp.row(1) - vp.row(0)).transpose();
    double angle = std::atan2(d.y(), d.x());
    if (k > 0) angle += 2.0 * std::numbers::pi * std::round(((*phi)(k - 1) - angle) / (2.0 * std::numbers::pi));
    (*phi)(k) = angle;
  }
}

// A curve's base in one view: drawn_vp, the stroke as that view sees it; line_vp, the line it follows
// there (followed_line).
SpaceTimeCurve curve_in_view(const CurveBase& curve, const Polyline2& drawn_vp, const Polyline2& line_vp, double b,
                             const SpaceTimeCurveOptions& options, const std::optional<StrokeFeatures>& features) {
  if (!(curve.trail_behind > 0.0)) return build_space_time_curve(line_vp, b, options, features, &drawn_vp);
  SpaceTimeCurve out;
  out.dloa = std::make_shared<const TrailingDloa>(line_vp, curve.trail_behind, b, options.stretch);
  out.features = features ? *features : detect_features(line_vp, options.features);
  out.parts = {{Behavior::kPath, 0.0, 1.0, 0.0, 1.0}};
  return out;
}

}  // namespace

// The motion's stack as built once: the base in the first frame's view (and what other views need
// to rebuild it), and every over-sketched key resolved to a node, in stack order.
struct Bake::Stack {
  std::optional<SpaceTimeCurve> curve;  // a curve base, in the first view
  SpaceTimeCurveOptions options;
  std::vector<KeyLine> key_lines;       // a key-lines base, projected (view-independent)
  double period = 0.0;                  // its loop (0: none)
  Points2 carried_root_vp;              // carried key lines: per frame, the frame carrying them (empty: none)
  Eigen::VectorXd carried_phi;
  struct Node {
    size_t layer = 0;
    size_t key = 0;                     // its index in the layer's keys as given
    double t = 0.0;                     // its time
    Points2 key_vp;                     // oriented as matched
    Influence influence;
    bool relative = false;
    bool replaces = false;              // takes the place of key line `replaced` (no blend)
    size_t replaced = 0;
    Points2 reference_vp;
    Eigen::VectorXd reference_s;
    bool wave = false;                  // a wave layer's one node (key_vp: the wave, projected)
    double window = 0.0;
    WaveDloa::Options wave_options;
  };
  std::vector<Node> nodes;              // layers bottom first, each layer's keys in time order
  DloaPtr full;                         // the whole stack in the first view
};

Bake::~Bake() = default;

Bake::Bake(BakeInput input, BakeResult&& storage) : in_(std::move(input)), stack_(std::make_unique<Stack>()) {
  const BakeInput& in = in_;
  const Rig& rig = in.rig;
  rig.chain.validate();
  world_from_armature_ = armature_per_frame(rig.world_from_armature, rig.world_from_armature_per_frame, rig.cameras);
  if (!rig.root_parent_pose_per_frame.empty()) {
    if (rig.root_parent_pose_per_frame.size() != rig.cameras.size()) {
      throw std::invalid_argument("a moving parent needs one pose per frame of the bake");
    }
    for (const Mat4& m : rig.root_parent_pose_per_frame) {
      if (!m.allFinite() || std::abs(m.topLeftCorner<3, 3>().determinant()) < 1e-15) {
        throw std::invalid_argument("the body line's parent has a degenerate or non-finite pose at a frame");
      }
    }
  }
  if (!(in.default_span > 0.0) || !std::isfinite(in.default_span)) {
    throw std::invalid_argument("the default interval of influence must be a positive time");
  }
  BakeResult& out = out_;
  out = reuse(std::move(storage));
  s_ = rig.chain.joint_parameters();
  Stack& stack = *stack_;
  const Camera& first_view = rig.cameras[0];
  // The body line at rest as the first frame's camera sees it: a curve's b and a wave's window are
  // measured by it.
  const Points3 rest_joints_as = rig.chain.joints_as();
  Points3 rest_joints_ws(rest_joints_as.rows(), 3);
  for (Eigen::Index j = 0; j < rest_joints_as.rows(); ++j) {
    rest_joints_ws.row(j) = (world_from_armature_[0] * rest_joints_as.row(j).transpose().homogeneous()).head<3>().transpose();
  }
  const Points2 rest_vp = project_all(first_view, rest_joints_ws);

  if (const auto* curve = std::get_if<CurveBase>(&in.base)) {
    if (curve->stroke_ws.rows() < 2) {
      std::ostringstream msg;
      msg << "the stroke has " << curve->stroke_ws.rows() << " point" << (curve->stroke_ws.rows() == 1 ? "" : "s")
          << "; at least 2 are needed";
      throw std::invalid_argument(msg.str());
    }
    out.timing = curve->timing == TimingChoice::kArcLength
                     ? arc_length_parameter(curve->stroke_ws)
                     : clean_timing(curve->stroke_ws,
                                    curve->timing == TimingChoice::kPen ? curve->delta_time : Eigen::VectorXd());
    // b from the rest pose and the stroke as the first frame's camera sees them (rest_vp).
    // The features are found on the stroke as drawn (first view); the line follows a C1 curve
    // through its samples (smooth_polyline), keeping corners at the cusps. Corners found in the
    // first view are kept in every view (a turn near the threshold must not become a corner in
    // some frames only).
    stack.options.behavior = curve->behavior;
    stack.options.stretch = curve->stretch;
    stack.options.contact_fraction = curve->contact_fraction;
    const Polyline2 drawn_vp(project_all(first_view, curve->stroke_ws), out.timing.u);
    const StrokeFeatures features = detect_features(drawn_vp, stack.options.features);
    out.line_corners = line_corners(drawn_vp, features);
    out.line_vp = followed_line(drawn_vp, out.line_corners);
    if (curve->trail_behind > 0.0 && curve->behavior != BehaviorChoice::kAuto &&
        curve->behavior != BehaviorChoice::kPath) {
      throw std::invalid_argument("a line continuing another follows its curve: its behavior must be path");
    }
    out.body_ratio = body_ratio(rest_vp, out.line_vp);
    stack.curve = curve_in_view(*curve, drawn_vp, out.line_vp, out.body_ratio, stack.options, features);
    out.features = stack.curve->features;
    out.parts = stack.curve->parts;
    out.contacts = stack.curve->contacts;
  } else {
    const auto& keyed = std::get<KeyLinesBase>(in.base);
    if (keyed.keys.empty()) throw std::invalid_argument("no key lines to interpolate");
    for (const KeyLineWs& key : keyed.keys) {
      if (key.points_ws.rows() < 2) throw std::invalid_argument("a key line has fewer than 2 points");
      stack.key_lines.push_back({key.t, project_all(key.camera, key.points_ws)});
    }
    stack.period = keyed.period;
    if (keyed.carried) {
      if (!in.layers.empty()) {
        throw std::invalid_argument("key lines carried by what the line hangs from take no layers above them");
      }
      carrying_frames(rig, world_from_armature_, &stack.carried_root_vp, &stack.carried_phi);
      const CarriedDloa frame(std::make_shared<const KeyframedDloa>(stack.key_lines), stack.carried_root_vp,
                              stack.carried_phi);
      for (KeyLine& key : stack.key_lines) {  // each into the frame of its time
        const auto [root, phi] = frame.frame_at(key.t);
        const Eigen::Rotation2Dd back(-phi);
        for (Eigen::Index j = 0; j < key.points_vp.rows(); ++j) {
          key.points_vp.row(j) = (back * (Vec2(key.points_vp.row(j).transpose()) - root)).transpose();
        }
      }
    }
    KeyframedDloa check(stack.key_lines, stack.period);  // its checks (times, loop), before the layers use them
  }

  // The layers' keys: times, intervals, orientation, in stack order. Each node's line underneath
  // (for its orientation) is the stack built so far.
  out.layer_keys.assign(in.layers.size(), {});
  bool only_sketches_below = true;  // key lines can still be replaced
  for (size_t l = 0; l < in.layers.size(); ++l) {
    if (const auto* twist = std::get_if<TwistLayer>(&in.layers[l])) {
      const std::string what = "the twist of layer " + std::to_string(l + 1);
      if (twist->cans.empty()) throw std::invalid_argument(what + " has no cans");
      for (size_t i = 0; i < twist->cans.size(); ++i) {
        const TwistCan& can = twist->cans[i];
        if (!(can.s >= 0.0 && can.s <= 1.0 && can.t >= -1e-12 && can.t <= 1.0 + 1e-12 && std::isfinite(can.angle))) {
          throw std::invalid_argument(what + ": can " + std::to_string(i + 1) +
                                      " lies outside the line (s in [0, 1]) or the motion's range, or has no angle");
        }
        for (size_t j = 0; j < i; ++j) {
          if (twist->cans[j].s == can.s && twist->cans[j].t == can.t) {
            throw std::invalid_argument(what + ": cans " + std::to_string(j + 1) + " and " + std::to_string(i + 1) +
                                        " are at one point of the line at one time");
          }
        }
      }
      continue;  // (it turns the bones after the match: the line is the one underneath)
    }
    if (const auto* wave = std::get_if<WaveLayer>(&in.layers[l])) {
      only_sketches_below = false;
      const std::string what = "the wave of layer " + std::to_string(l + 1);
      if (wave->points_ws.rows() < 2 || !wave->points_ws.allFinite()) {
        throw std::invalid_argument(what + " needs at least 2 finite points");
      }
      Stack::Node node;
      node.layer = l;
      node.wave = true;
      node.key_vp = project_all(wave->camera, wave->points_ws);
      const double wave_length = length_of(node.key_vp), body_length = length_of(rest_vp);
      if (!(wave_length > 0.0)) throw std::invalid_argument(what + " has no length as its camera sees it");
      node.window = body_length / wave_length;
      if (node.window > 1.0) {
        std::ostringstream msg;
        msg.precision(3);
        msg << what << " is shorter than the body line as the camera sees it (body " << body_length << ", wave "
            << wave_length << " in view-plane units): draw the wave at least as long as the body";
        throw std::invalid_argument(msg.str());
      }
      if (!std::isfinite(wave->cycles) || !std::isfinite(wave->amplitude)) {
        throw std::invalid_argument(what + ": its cycles and amplitude must be finite");
      }
      const Influence& in_w = wave->influence;
      if (!(in_w.start <= in_w.peak && in_w.hold >= 0.0 && in_w.peak + in_w.hold <= in_w.end)) {
        throw std::invalid_argument(what + ": its interval of influence needs start <= peak <= peak + hold <= end");
      }
      node.wave_options = WaveDloa::Options{wave->cycles, wave->travel, wave->amplitude, wave->influence};
      stack.nodes.push_back(std::move(node));
      continue;
    }
    const auto* layer = std::get_if<SketchLayer>(&in.layers[l]);
    if (layer == nullptr) {
      only_sketches_below = false;
      continue;
    }
    const size_t count = layer->keys.size();
    std::vector<double> t(count);
    std::vector<Points2> key_vp(count);
    for (size_t k = 0; k < count; ++k) {
      const SketchedKey& key = layer->keys[k];
      if (key.points_ws.rows() < 2 || !key.points_ws.allFinite()) {
        throw std::invalid_argument(key_name(l, k) + " needs at least 2 finite points");
      }
      key_vp[k] = project_all(key.camera, key.points_ws);
      if (key.time == SketchedKey::Time::kNearestOnCurve) {
        if (!stack.curve) {
          throw std::invalid_argument(key_name(l, k) + " takes its time from the curve, but the motion's base is key "
                                                       "lines: give it its frame");
        }
        t[k] = nearest_time_on_curve(out.line_vp, out.body_ratio, key_vp[k]);
      } else {
        t[k] = key.t;
      }
      if (!(t[k] >= -1e-12 && t[k] <= 1.0 + 1e-12)) {
        throw std::invalid_argument(key_name(l, k) + " lies outside the motion's range");
      }
    }
    std::vector<size_t> order(count);
    std::iota(order.begin(), order.end(), size_t(0));
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return t[a] < t[b]; });
    for (size_t i = 1; i < count; ++i) {
      if (std::abs(t[order[i]] - t[order[i - 1]]) <= 1e-9) {
        throw std::invalid_argument("two keys of layer " + std::to_string(l + 1) + " (" +
                                    std::to_string(order[i - 1] + 1) + " and " + std::to_string(order[i] + 1) +
                                    ") are at one time");
      }
    }
    out.layer_keys[l].resize(count);
    for (size_t i = 0; i < count; ++i) {
      const size_t k = order[i];
      const SketchedKey& key = layer->keys[k];
      ResolvedKey& resolved = out.layer_keys[l][k];
      resolved.t = t[k];
      Stack::Node node;
      node.layer = l;
      node.key = k;
      node.t = t[k];
      node.relative = key.relative;
      // A key at a key line's time on a key-lines base takes that key line's place.
      if (!key.relative && only_sketches_below && !stack.key_lines.empty()) {
        for (size_t j = 0; j < stack.key_lines.size(); ++j) {
          if (std::abs(stack.key_lines[j].t - t[k]) <= 1e-9) node.replaces = true, node.replaced = j;
        }
      }
      if (node.replaces) {
        resolved.start = resolved.end = t[k];
        resolved.replaces_key_line = true;
        node.key_vp = key_vp[k];  // KeyframedDloa orients it against the key line before it
        stack.nodes.push_back(std::move(node));
        continue;
      }
      // The interval: up to the neighbouring keys (this layer's, a key-lines base's), else the default span.
      double previous = -std::numeric_limits<double>::infinity(), next = std::numeric_limits<double>::infinity();
      auto neighbour = [&](double other) {
        if (other < t[k] - 1e-9) previous = std::max(previous, other);
        if (other > t[k] + 1e-9) next = std::min(next, other);
      };
      for (size_t j = 0; j < count; ++j) {
        if (j != k) neighbour(t[j]);
      }
      for (const KeyLine& line : stack.key_lines) neighbour(line.t);
      const double before = std::isnan(key.before) ? (std::isfinite(previous) ? t[k] - previous : in.default_span)
                                                   : key.before;
      const double after = std::isnan(key.after) ? (std::isfinite(next) ? next - t[k] : in.default_span) : key.after;
      if (!(before > 0.0 && after > 0.0 && std::isfinite(before) && std::isfinite(after))) {
        throw std::invalid_argument("the interval of influence of " + key_name(l, k) +
                                    " does not hold its key: it must start before the key and end after it");
      }
      node.influence = Influence{t[k] - before, t[k], t[k] + after};
      resolved.start = node.influence.start;
      resolved.end = node.influence.end;
      Points2 ends;
      if (key.relative) {
        if (key.reference_vp.rows() < 2 || key.reference_s.size() != key.reference_vp.rows()) {
          throw std::invalid_argument(key_name(l, k) + " is relative but has no reference line (at least 2 points, "
                                                       "one parameter each)");
        }
        node.reference_vp = key.reference_vp;
        node.reference_s = key.reference_s;
        ends = key.reference_vp;
      } else {
        ends = stack_for(0, SIZE_MAX)->at(t[k], Eigen::Vector2d(0.0, 1.0)).points();
      }
      resolved.reversed = drawn_reversed(key_vp[k], ends);
      node.key_vp = resolved.reversed ? Points2(key_vp[k].colwise().reverse()) : key_vp[k];
      stack.nodes.push_back(std::move(node));
    }
  }
  stack.full = stack_for(0, SIZE_MAX);
}

double Bake::time_at_curve_point(double arc_fraction) const {
  if (!stack_->curve) throw std::invalid_argument("a time from the curve needs a space-time curve base, not key lines");
  if (!(arc_fraction >= 0.0 && arc_fraction <= 1.0)) {
    throw std::invalid_argument("a point of the curve is a fraction of its length in [0, 1]");
  }
  const Points2& p = out_.line_vp.points();
  const Eigen::VectorXd& u = out_.line_vp.parameters();
  Eigen::VectorXd arc = Eigen::VectorXd::Zero(p.rows());
  for (Eigen::Index j = 1; j < p.rows(); ++j) arc(j) = arc(j - 1) + (p.row(j) - p.row(j - 1)).norm();
  const double want = arc_fraction * arc(arc.size() - 1);
  const Eigen::Index j = std::min<Eigen::Index>(
      static_cast<Eigen::Index>(std::upper_bound(arc.data(), arc.data() + arc.size(), want) - arc.data()), p.rows() - 1);
  const double f = j > 0 && arc(j) > arc(j - 1) ? (want - arc(j - 1)) / (arc(j) - arc(j - 1)) : 0.0;
  const double at = j > 0 ? (1.0 - f) * u(j - 1) + f * u(j) : u(0);
  return time_at_parameter(at, out_.body_ratio);
}

// The stack in frame f's view with the layers below `layers` applied (of them, the first `nodes`
// keys). The full stack in the first view is kept (stack_->full); the others are built on demand.
DloaPtr Bake::stack_for(Eigen::Index frame, size_t layers, size_t nodes) const {
  const Stack& stack = *stack_;
  const Camera& view = in_.rig.cameras[static_cast<size_t>(frame)];
  const bool first = same_view(view, in_.rig.cameras[0]);
  const auto applied = stack.nodes.begin() + static_cast<std::ptrdiff_t>(std::min(nodes, stack.nodes.size()));
  if (first && layers >= in_.layers.size() && applied == stack.nodes.end() && stack.full) return stack.full;
  DloaPtr line;
  if (stack.curve) {
    if (first) {
      line = stack.curve->dloa;
    } else {
      const auto& curve = std::get<CurveBase>(in_.base);
      const Polyline2 seen(project_all(view, curve.stroke_ws), out_.timing.u);
      line = curve_in_view(curve, seen, followed_line(seen, out_.line_corners), out_.body_ratio, stack.options,
                           out_.features)
                 .dloa;
    }
  } else {
    std::vector<KeyLine> keys = stack.key_lines;
    for (auto node = stack.nodes.begin(); node != applied; ++node) {
      if (node->layer < layers && node->replaces) keys[node->replaced].points_vp = node->key_vp;
    }
    line = std::make_shared<const KeyframedDloa>(std::move(keys), stack.period);
    if (stack.carried_phi.size()) line = std::make_shared<const CarriedDloa>(line, stack.carried_root_vp, stack.carried_phi);
  }
  for (auto it = stack.nodes.begin(); it != applied; ++it) {
    const Stack::Node& node = *it;
    if (node.layer >= layers || node.replaces) continue;
    if (node.wave) {
      line = std::make_shared<const WaveDloa>(line, node.key_vp, node.window, node.wave_options);
    } else if (node.relative) {
      line = std::make_shared<const RelativeKeyDloa>(line, node.key_vp, node.reference_vp, node.reference_s,
                                                     node.influence);
    } else {
      auto key = std::make_shared<const KeyframedDloa>(std::vector<KeyLine>{{node.influence.peak, node.key_vp}});
      line = std::make_shared<const BlendDloa>(line, key, node.influence);
    }
  }
  return line;
}

Points2 Bake::line_at(double t, const Eigen::VectorXd& s, size_t layers, Eigen::Index frame) const {
  if (frame < 0 || frame >= static_cast<Eigen::Index>(in_.rig.cameras.size())) {
    throw std::invalid_argument("line_at: the frame lies outside the bake's frames");
  }
  if (!std::isfinite(t)) throw std::invalid_argument("line_at: the time must be finite");
  return stack_for(frame, layers)->at(t, s).points();
}

Points2 Bake::line_under(size_t layer, size_t key, const Eigen::VectorXd& s, Eigen::Index frame) const {
  if (frame < 0 || frame >= static_cast<Eigen::Index>(in_.rig.cameras.size())) {
    throw std::invalid_argument("line_under: the frame lies outside the bake's frames");
  }
  const std::vector<Stack::Node>& nodes = stack_->nodes;
  for (size_t i = 0; i < nodes.size(); ++i) {
    if (nodes[i].layer == layer && nodes[i].key == key) return stack_for(frame, SIZE_MAX, i)->at(nodes[i].t, s).points();
  }
  throw std::invalid_argument("line_under: " + key_name(layer, key) + " is not there");
}

Eigen::Index Bake::frame_count() const { return static_cast<Eigen::Index>(in_.rig.cameras.size()); }

Eigen::Index Bake::solve_next(Eigen::Index count) {
  if (solved_) throw std::logic_error("Bake::solve_next: already solved");
  const Rig& rig = in_.rig;
  if (!started_) {
    start_frames(rig.chain, frame_count(), &out_);
    started_ = true;
  }
  const Eigen::Index first = frames_solved_, last = std::min(frame_count(), first + std::max<Eigen::Index>(0, count));
  if (last == first) return last;
  // Each chunk of frames follows the stack in its frames' views: the first view's (shared:
  // evaluating a DLOA is safe from several threads), or its own, built for a view that differs.
  solve_frames(rig.chain, world_from_armature_, rig.cameras,
               [&] {
                 return [&, own = DloaPtr(), own_view = Eigen::Index(-1)](Eigen::Index f, double t) mutable {
                   const Camera& view = rig.cameras[static_cast<size_t>(f)];
                   if (same_view(view, rig.cameras[0])) return stack_->full->at(t, s_).points();
                   if (own_view < 0 || !same_view(view, rig.cameras[static_cast<size_t>(own_view)])) {
                     own = stack_for(f, SIZE_MAX);
                     own_view = f;
                   }
                   return own->at(t, s_).points();
                 };
               },
               &out_, rig.root_parent_pose_per_frame, first, last);
  frames_solved_ = last;
  return last;
}

BakeResult Bake::solve() {
  if (solved_) throw std::logic_error("Bake::solve: already solved");
  solve_next(frame_count() - frames_solved_);
  solved_ = true;
  const Rig& rig = in_.rig;
  continuous_quaternions(rig.chain.bone_count(), &out_.channels);
  // Twists, after the match: each bone rolled about its own axis by the twist at its middle (the
  // line's direction through it: a bone running against the line rolls by minus the twist).
  const auto frames = out_.channels.rows();
  Eigen::MatrixXd rolls = Eigen::MatrixXd::Zero(frames, rig.chain.bone_count());
  bool twisted = false;
  std::vector<double> middles, along;  // (a bone running against the line rolls the other way about its own axis)
  for (const Layer& layer : in_.layers) {
    const auto* twist = std::get_if<TwistLayer>(&layer);
    if (twist == nullptr) continue;
    if (middles.empty()) middles = bone_middles(rig.chain, s_, &along);
    const TwistAlong along_line(twist->cans, middles);
    for (Eigen::Index f = 0; f < frames; ++f) {
      const double t = frames > 1 ? double(f) / double(frames - 1) : 0.0;
      const std::vector<double> w = along_line.weights(t);
      for (size_t k = 0; k < w.size(); ++k) {
        if (w[k] == 0.0) continue;
        for (int b = 0; b < rig.chain.bone_count(); ++b) {
          rolls(f, b) += w[k] * along_line.at[k][static_cast<size_t>(b)] * along[static_cast<size_t>(b)];
        }
      }
    }
    twisted = true;
  }
  if (twisted) apply_rolls(rig.chain, rolls, &out_.channels);
  return std::move(out_);
}

BakeResult bake(const BakeInput& in, BakeResult&& storage) { return Bake(in, std::move(storage)).solve(); }

// The add-on guesses a sparse bake's key count from these seeds (ChainKeys.make_sparse): only its
// speed depends on that guess.
constexpr int kSeedSpacing = 16;

SparseBakeKeys fit_bake_keys(const BakeResult& dense, const Rig& rig, double tolerance,
                             const std::vector<int>& forced_frames) {
  const ChainRest& chain = rig.chain;
  const std::vector<Camera>& cameras = rig.cameras;
  const std::vector<Mat4> arm = armature_per_frame(rig.world_from_armature, rig.world_from_armature_per_frame, cameras);
  const int n = chain.bone_count();
  const auto frames = static_cast<Eigen::Index>(cameras.size());
  if (dense.channels.rows() != frames || dense.channels.cols() != 10 * n) {
    throw std::invalid_argument("the dense bake does not match the body line and frames");
  }
  const Channels& channels = dense.channels;
  // Each frame's view of armature space (the camera's inverse once per frame, not per point).
  // Per-frame scratch kept on the calling thread from one fit to the next (no fresh pages). Named
  // through plain references: a lambda run on a worker thread that named the thread_local itself
  // would see that worker's own copy.
  thread_local std::vector<Mat4> camera_from_armature_kept;
  thread_local Eigen::MatrixXd seen_kept;
  std::vector<Mat4>& camera_from_armature = camera_from_armature_kept;
  Eigen::MatrixXd& seen = seen_kept;
  camera_from_armature.resize(static_cast<size_t>(frames));
  // (An affine map: its top three rows; an orthographic view needs only the first two.)
  auto seen_at = [&](size_t f, const Vec3& p_as) -> Vec2 {
    const Mat4& m = camera_from_armature[f];
    const Vec2 xy = m.topLeftCorner<2, 3>() * p_as + m.topRightCorner<2, 1>();
    if (cameras[f].orthographic) return xy;
    return xy / -(m.block<1, 3>(2, 0).dot(p_as) + m(2, 3));
  };
  // The dense joints as each frame's camera sees them, and the line's length there (frames are
  // independent: split between threads).
  const auto joints = dense.joints_as.cols() / 3;
  seen.resize(frames, 2 * joints);
  Eigen::VectorXd line_length(frames);
  parallel_chunks(static_cast<int>(frames), std::max(1, 4000 / static_cast<int>(std::max<Eigen::Index>(1, joints))),
                  [&](int begin, int end) {
                    for (int f = begin; f < end; ++f) {
                      const auto k = static_cast<size_t>(f);
                      camera_from_armature[k] = cameras[k].world_from_camera.inverse() * arm[k];
                      double length = 0.0;
                      for (Eigen::Index j = 0; j < joints; ++j) {
                        seen.block<1, 2>(f, 2 * j) =
                            seen_at(k, dense.joints_as.block<1, 3>(f, 3 * j).transpose()).transpose();
                        if (j > 0) length += (seen.block<1, 2>(f, 2 * j) - seen.block<1, 2>(f, 2 * (j - 1))).norm();
                      }
                      line_length(f) = length > 0.0 ? length : 1.0;
                    }
                  });
  const ChainSolver solver(chain);
  // The error of rows [begin, end) of a block starting at frame `first`, into out. Forward
  // kinematics straight from the rows (3x3 parts, joints only); the scratch is this call's own.
  auto error_rows = [&](int first, const Eigen::Ref<const Channels>& block, Eigen::Index begin, Eigen::Index end,
                        Eigen::VectorXd* out) {
    std::vector<ChainSolver::BonePose> pose;
    Points3 fk_joints;
    for (Eigen::Index r = begin; r < end; ++r) {
      const auto f = static_cast<size_t>(first + r);
      solver.forward_kinematics(block.row(r).data(), &pose, &fk_joints);
      // The largest squared drift, its square root once (the same as the largest root).
      double worst_sq = 0.0;
      for (Eigen::Index j = 0; j < joints; ++j) {
        const Vec2 p = seen_at(f, fk_joints.row(j).transpose());
        worst_sq = std::max(
            worst_sq, (p - seen.block<1, 2>(static_cast<Eigen::Index>(f), 2 * j).transpose()).squaredNorm());
      }
      (*out)(r) = std::sqrt(worst_sq) / line_length(static_cast<Eigen::Index>(f));
    }
  };
  // Rows are independent: long blocks (the first pass over every frame) are split between threads.
  const int min_rows = std::max(1, 2000 / std::max(1, n));
  const KeyFitError error = [&](int first, const Eigen::Ref<const Channels>& block) {
    Eigen::VectorXd out(block.rows());
    parallel_chunks(static_cast<int>(block.rows()), min_rows,
                    [&](int begin, int end) { error_rows(first, block, begin, end, &out); });
    return out;
  };
  // Keys every 16 frames to start from: the fit then mostly checks and refines, instead of
  // finding each of them by halving (about 3x fewer frames go through forward kinematics; a key
  // every 16 frames is 16x fewer keys than frames, below what the tolerance usually needs anyway).
  KeyFitOptions options;
  options.forced_frames = forced_frames;
  options.keep_reconstruction = false;
  for (int f = kSeedSpacing; f < static_cast<int>(frames) - kSeedSpacing / 2; f += kSeedSpacing) {
    options.forced_frames.push_back(f);
  }
  SparseBakeKeys out;
  out.fit = fit_keys(channels, error, tolerance, options);
  out.handles = handles(out.fit.keys);
  return out;
}

}  // namespace sts
