#include "spacetime_sketch/bake.hpp"

#include "spacetime_sketch/parallel.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <numbers>
#include <sstream>
#include <stdexcept>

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

// Solves the chain at every frame against the targets the line gives, filling the per-frame
// arrays of out. The frames are cut into chunks solved in parallel: make_line() gives each chunk
// its own line, a callable line(f, t) returning the #J view-plane targets at frame f (time t),
// called for the chunk's frames in order. Each frame is worked out on its own (the result does not
// depend on the threads); the quaternions are made continuous from frame to frame last. An error
// is the one the first failing frame throws, as if the frames were solved in order.
template <typename MakeLine>
void solve_frames(const ChainRest& chain, const std::vector<Mat4>& world_from_armature,
                  const std::vector<Camera>& cameras, const MakeLine& make_line, PathBakeResult* out) {
  const ChainSolver solver(chain);
  const int n = chain.bone_count();
  const auto joints = static_cast<int>(solver.joint_refs().size());
  const auto frames = static_cast<Eigen::Index>(cameras.size());
  out->joint_parameters = chain.joint_parameters();
  out->channels.resize(frames, 10 * n);
  out->joints_as.resize(frames, 3 * joints);
  out->targets_vp.resize(frames, 2 * joints);
  // Enough work per chunk to outweigh waking a worker (about 30 us).
  const int min_chunk = std::max(1, 2000 / std::max(1, n));
  std::vector<int> fallbacks(static_cast<size_t>(frames), 0), out_of_reach(static_cast<size_t>(frames), 0);
  parallel_chunks(static_cast<int>(frames), min_chunk, [&](int begin, int end) {
    auto line = make_line();
    ChainPose pose;  // reused from frame to frame (no allocation per frame)
    for (int f = begin; f < end; ++f) {
      const double t = frames > 1 ? double(f) / double(frames - 1) : 0.0;
      const Points2 targets = line(f, t);
      if (!targets.allFinite()) throw std::invalid_argument("the line of action is not finite at a frame");
      out->targets_vp.row(f) = Eigen::Map<const Eigen::RowVectorXd>(targets.data(), 2 * joints);
      solver.solve(world_from_armature[static_cast<size_t>(f)], cameras[static_cast<size_t>(f)], targets, &pose, false);
      fallbacks[static_cast<size_t>(f)] = pose.fallbacks;
      out_of_reach[static_cast<size_t>(f)] = pose.out_of_reach;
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
  for (Eigen::Index f = 0; f < frames; ++f) {
    out->fallbacks += fallbacks[static_cast<size_t>(f)];
    out->out_of_reach += out_of_reach[static_cast<size_t>(f)];
  }
  // Continuous quaternions: each the sign nearer the previous frame's (q and -q are one rotation).
  for (Eigen::Index f = 1; f < frames; ++f) {
    double* row = out->channels.row(f).data();
    const double* before = out->channels.row(f - 1).data();
    for (int i = 0; i < n; ++i, row += 10, before += 10) {
      const double dot = row[0] * before[0] + row[1] * before[1] + row[2] * before[2] + row[3] * before[3];
      if (dot < 0.0) {
        for (int k = 0; k < 4; ++k) row[k] = -row[k];
      }
    }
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
PathBakeResult reuse(PathBakeResult&& storage) {
  PathBakeResult out;
  out.channels = std::move(storage.channels);
  out.joints_as = std::move(storage.joints_as);
  out.targets_vp = std::move(storage.targets_vp);
  return out;
}

}  // namespace

PathBake::PathBake(PathBakeInput input, PathBakeResult&& storage) : in_(std::move(input)) {
  const PathBakeInput& in = in_;
  if (in.stroke_ws.rows() < 2) {
    std::ostringstream msg;
    msg << "the stroke has " << in.stroke_ws.rows() << " point" << (in.stroke_ws.rows() == 1 ? "" : "s")
        << "; at least 2 are needed";
    throw std::invalid_argument(msg.str());
  }
  in.chain.validate();
  world_from_armature_ = armature_per_frame(in.world_from_armature, in.world_from_armature_per_frame, in.cameras);

  PathBakeResult& out = out_;
  out = reuse(std::move(storage));
  out.timing = in.use_arc_length ? arc_length_parameter(in.stroke_ws)
                                 : clean_timing(in.stroke_ws, in.use_pen_timing ? in.delta_time : Eigen::VectorXd());

  // b from the rest pose and the stroke as the first frame's camera sees them.
  const Points3 rest_joints_as = in.chain.joints_as();
  Points3 rest_joints_ws(rest_joints_as.rows(), 3);
  for (Eigen::Index j = 0; j < rest_joints_as.rows(); ++j) {
    rest_joints_ws.row(j) = (world_from_armature_[0] * rest_joints_as.row(j).transpose().homogeneous()).head<3>().transpose();
  }
  // The features are found on the stroke as drawn (first view); the line follows a C1 curve
  // through its samples (smooth_polyline), keeping corners at the cusps.
  options_.behavior = in.behavior;
  options_.stretch = in.stretch;
  options_.contact_fraction = in.contact_fraction;
  const Polyline2 drawn_vp(project_all(in.cameras[0], in.stroke_ws), out.timing.u);
  const StrokeFeatures features = detect_features(drawn_vp, options_.features);
  // Corners: found in the first view and kept in every view (a turn near the threshold must not
  // become a corner in some frames only).
  out.line_corners = line_corners(drawn_vp, features);
  out.line_vp = followed_line(Polyline2(project_all(in.cameras[0], in.stroke_ws), out.timing.u), out.line_corners);
  out.body_ratio = body_ratio(project_all(in.cameras[0], rest_joints_ws), out.line_vp);
  curve_ = build_space_time_curve(out.line_vp, out.body_ratio, options_, features);
  out.features = curve_.features;
  out.parts = curve_.parts;
  out.contacts = curve_.contacts;
  s_ = in.chain.joint_parameters();
}

PathBakeResult PathBake::solve() {
  if (solved_) throw std::logic_error("PathBake::solve: already solved");
  solved_ = true;
  const PathBakeInput& in = in_;
  PathBakeResult& out = out_;
  const auto followed = [&](const Camera& camera) {
    return followed_line(Polyline2(project_all(camera, in.stroke_ws), out.timing.u), out.line_corners);
  };
  // Each chunk of frames follows the line in its frames' views: the first view's curve (shared:
  // evaluating a DLOA is safe from several threads), or its own, built for a view that differs,
  // with the features found in the first view.
  const auto same_view = [](const Camera& a, const Camera& b) {
    return a.orthographic == b.orthographic && a.world_from_camera.isApprox(b.world_from_camera, 0.0);
  };
  solve_frames(in.chain, world_from_armature_, in.cameras,
               [&] {
                 return [&, own = std::optional<SpaceTimeCurve>(), own_view = Eigen::Index(-1)](
                            Eigen::Index f, double t) mutable {
                   const Camera& view = in.cameras[static_cast<size_t>(f)];
                   if (same_view(view, in.cameras[0])) return curve_.dloa->at(t, s_).points();
                   if (own_view < 0 || !same_view(view, in.cameras[static_cast<size_t>(own_view)])) {
                     own = build_space_time_curve(followed(view), out.body_ratio, options_, out.features);
                     own_view = f;
                   }
                   return own->dloa->at(t, s_).points();
                 };
               },
               &out);
  return std::move(out);
}

PathBakeResult bake_path_following(const PathBakeInput& in, PathBakeResult&& storage) {
  return PathBake(in, std::move(storage)).solve();
}

KeyedBake::KeyedBake(KeyedBakeInput input, PathBakeResult&& storage) : in_(std::move(input)) {
  const KeyedBakeInput& in = in_;
  if (in.keys.empty()) throw std::invalid_argument("no key lines to interpolate");
  in.chain.validate();
  world_from_armature_ = armature_per_frame(in.world_from_armature, in.world_from_armature_per_frame, in.cameras);
  std::vector<KeyLine> keys;
  for (const KeyLineWs& key : in.keys) {
    if (key.points_ws.rows() < 2) throw std::invalid_argument("a key line has fewer than 2 points");
    keys.push_back({key.t, project_all(key.camera, key.points_ws)});
  }
  dloa_ = std::make_unique<const KeyframedDloa>(std::move(keys));
  out_ = reuse(std::move(storage));
}

PathBakeResult KeyedBake::solve() {
  if (solved_) throw std::logic_error("KeyedBake::solve: already solved");
  solved_ = true;
  const Eigen::VectorXd s = in_.chain.joint_parameters();
  const KeyframedDloa& dloa = *dloa_;
  solve_frames(in_.chain, world_from_armature_, in_.cameras,
               [&] { return [&](Eigen::Index, double t) { return dloa.at(t, s).points(); }; }, &out_);
  return std::move(out_);
}

PathBakeResult bake_keyframed(const KeyedBakeInput& in, PathBakeResult&& storage) {
  return KeyedBake(in, std::move(storage)).solve();
}

// The add-on guesses a sparse bake's key count from these seeds (ChainKeys.make_sparse): only its
// speed depends on that guess.
constexpr int kSeedSpacing = 16;

SparseBakeKeys fit_bake_keys(const PathBakeResult& dense, const ChainRest& chain, const Mat4& world_from_armature,
                             const std::vector<Mat4>& world_from_armature_per_frame,
                             const std::vector<Camera>& cameras, double tolerance,
                             const std::vector<int>& forced_frames) {
  const std::vector<Mat4> arm = armature_per_frame(world_from_armature, world_from_armature_per_frame, cameras);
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
