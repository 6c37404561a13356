#include "spacetime_sketch/bake.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace sts {

namespace {

Points2 project_all(const Camera& camera, const Points3& points_ws) {
  Points2 out(points_ws.rows(), 2);
  for (Eigen::Index j = 0; j < points_ws.rows(); ++j) out.row(j) = camera.project_vp(points_ws.row(j).transpose()).transpose();
  return out;
}

}  // namespace

PathBakeResult bake_path_following(const PathBakeInput& in) {
  if (in.stroke_ws.rows() < 2) {
    std::ostringstream msg;
    msg << "the stroke has " << in.stroke_ws.rows() << " point" << (in.stroke_ws.rows() == 1 ? "" : "s")
        << "; at least 2 are needed";
    throw std::invalid_argument(msg.str());
  }
  if (in.cameras.empty()) throw std::invalid_argument("no frames to bake (no camera per frame)");
  if (!in.world_from_armature.allFinite() || std::abs(in.world_from_armature.topLeftCorner<3, 3>().determinant()) < 1e-15) {
    throw std::invalid_argument("the armature's transform is degenerate (zero scale)");
  }
  in.chain.validate();

  PathBakeResult out;
  out.timing = clean_timing(in.stroke_ws, in.use_pen_timing ? in.delta_time : Eigen::VectorXd());
  const int n = in.chain.bone_count();
  const auto frames = static_cast<Eigen::Index>(in.cameras.size());
  out.joint_parameters = in.chain.joint_parameters();

  // b from the rest pose and the stroke as the first frame's camera sees them.
  const Points3 rest_joints_as = in.chain.joints_as();
  Points3 rest_joints_ws(rest_joints_as.rows(), 3);
  for (Eigen::Index j = 0; j < rest_joints_as.rows(); ++j) {
    rest_joints_ws.row(j) = (in.world_from_armature * rest_joints_as.row(j).transpose().homogeneous()).head<3>().transpose();
  }
  Polyline2 stroke_vp(project_all(in.cameras[0], in.stroke_ws), out.timing.u);
  const double b = body_ratio(project_all(in.cameras[0], rest_joints_ws), stroke_vp);
  PathFollowing dloa(std::move(stroke_vp), b);
  out.body_ratio = dloa.body_ratio();

  out.location.resize(frames, 3 * n);
  out.rotation.resize(frames, 4 * n);
  out.scale.resize(frames, 3 * n);
  out.joints_as.resize(frames, 3 * (n + 1));
  out.targets_vp.resize(frames, 2 * (n + 1));
  Points2 targets(n + 1, 2);
  std::vector<Quat> previous(n, Quat::Identity());
  for (Eigen::Index f = 0; f < frames; ++f) {
    const Camera& camera = in.cameras[f];
    if (f > 0 && !camera.world_from_camera.isApprox(in.cameras[f - 1].world_from_camera, 0.0)) {
      dloa.set_stroke(Polyline2(project_all(camera, in.stroke_ws), out.timing.u));  // the view at this frame
    }
    const double t = frames > 1 ? double(f) / double(frames - 1) : 0.0;
    for (int j = 0; j <= n; ++j) targets.row(j) = dloa.at(out.joint_parameters(j), t).transpose();
    const ChainPose pose = solve_chain(in.chain, in.world_from_armature, camera, targets);
    out.fallbacks += pose.fallbacks;
    for (int i = 0; i < n; ++i) {
      const Quat q = f > 0 ? compatible(pose.rotation[i], previous[i]) : pose.rotation[i];
      previous[i] = q;
      out.rotation.block<1, 4>(f, 4 * i) << q.w(), q.x(), q.y(), q.z();
      out.location.block<1, 3>(f, 3 * i) = pose.location[i].transpose();
      out.scale.block<1, 3>(f, 3 * i) = pose.scale[i].transpose();
    }
    for (int j = 0; j <= n; ++j) {
      out.joints_as.block<1, 3>(f, 3 * j) = pose.joints_as.row(j);
      out.targets_vp.block<1, 2>(f, 2 * j) = targets.row(j);
    }
  }
  return out;
}

}  // namespace sts
