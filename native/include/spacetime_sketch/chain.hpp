// Matching a chain of bones to a line of action (paper Sec. 6; notes §5).
#pragma once

#include "spacetime_sketch/geometry.hpp"

#include <vector>

namespace sts {

// How a bone takes its parent's scale (Blender's Bone.inherit_scale, the two modes solved here).
enum class InheritScale { kFull, kNone };

// A chain of n bones from a root bone to a tip bone, each the parent of the next, in rest pose.
// Joints are the n heads and the tip's tail: n + 1 points along the body line.
struct ChainRest {
  // #n rest matrices in armature space (Blender's Bone.matrix_local: columns X, Y, Z axes, the
  // bone points along +Y, translation = head).
  std::vector<Mat4> rest_as;
  std::vector<double> length;  // #n rest lengths (Bone.length)
  // How each bone inherits scale; the root's entry is about its parent outside the chain.
  std::vector<InheritScale> inherit_scale;
  // The root's parent outside the chain, if any: its pose and rest matrices (armature space),
  // taken as fixed for the whole bake. Identity when the root has no parent.
  Mat4 root_parent_pose_as = Mat4::Identity();
  Mat4 root_parent_rest_as = Mat4::Identity();
  // Where the joints sit along the line: by rest length from the root (false, the default [R]),
  // or evenly, joint i at i / n whatever the bones' lengths.
  bool even_joints = false;

  int bone_count() const { return static_cast<int>(rest_as.size()); }
  // Throws std::invalid_argument with the reason when the chain is unusable.
  void validate() const;
  // #(n + 1) rest joints in armature space.
  Points3 joints_as() const;
  // #(n + 1) joint parameters along the line: rest length from the root over the chain's length,
  // or i / n with even_joints.
  Eigen::VectorXd joint_parameters() const;
};

// The matched chain at one frame.
struct ChainPose {
  std::vector<Quat> rotation_as;   // #n bone orientations in armature space
  std::vector<double> stretch;     // #n scale along each bone's axis
  Points3 joints_as;               // #(n + 1) joints in armature space
  // Blender's local channels (PoseBone.location, rotation_quaternion, scale) giving that pose.
  std::vector<Vec3> location;
  std::vector<Quat> rotation;
  std::vector<Vec3> scale;
  int fallbacks = 0;  // bones that could not reach their target (seen end-on): kept unswung
};

// Solves the chain for targets at one frame, in closed form (no iterations).
// targets_vp: #(n + 1) view-plane targets z_i, one per joint.
// The root is placed on the ray through z_0 at its rest depth. Each bone then turns about the
// viewing ray through its head (for an orthographic camera: about the view direction, as in the
// paper) and stretches along its axis so that its tail lands on the ray through its target: the
// joint projects exactly onto the target, for any affine armature transform (the solve works in
// armature space, where rays stay rays). When the armature's transform is a similarity (rotation,
// translation, uniform scale), the turn is a turn about the viewing ray in world space too: it
// leaves the bone's component along that ray unchanged up to the stretch, and in orthographic views
// the stretch equals the paper's a_i(t) / a_i(0). Under non-uniform object scale the turn is about
// the ray's image in armature space: joints still land exactly, but depth and stretch differ from
// the paper's world-space construction.
// Child bones must not inherit scale (InheritScale::kNone) for the stretch to be exact.
ChainPose solve_chain(const ChainRest& chain, const Mat4& world_from_armature, const Camera& camera,
                      const Points2& targets_vp);

// Blender's local channels for a bone whose armature-space pose is pose_as, given the parent's
// pose and rest matrices (identity for no parent) and the bone's own rest matrix. Follows
// Blender's BKE_bone_parent_transform_calc_from_matrices for the FULL and NONE scale modes with
// inherited rotation and local location (checked against Blender 4.3 and 5.2 in tests).
void local_channels(const Mat4& parent_pose_as, const Mat4& parent_rest_as, const Mat4& rest_as,
                    InheritScale inherit, const Mat4& pose_as, Vec3* location, Quat* rotation, Vec3* scale);

}  // namespace sts
