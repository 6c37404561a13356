// Matching a body line of a rig to a line of action (paper Sec. 6; notes §5).
#pragma once

#include "spacetime_sketch/geometry.hpp"

#include <vector>

namespace sts {

// How a bone takes its parent's scale: Blender's Bone.inherit_scale, all six modes.
enum class InheritScale { kFull, kFixShear, kAverage, kAligned, kNone, kNoneLegacy };

// How a bone follows its part of the line (squash and stretch).
enum class BoneStretch {
  kStretch,  // the paper: the bone turns about the viewing ray and scales along its own axis
  kVolume,   // as kStretch, with the other two axes scaled by 1 / sqrt(stretch): volume kept
  kRigid,    // lengths kept: the bone turns (in depth too) so that its end lands on the target ray;
             // where the ray is out of reach it points at the ray's nearest point ("loose")
};

// A body line: the bones on the path between two end bones of one armature, in rest pose, in line
// order from the start bone to the end bone. The bone at index `common` is the common ancestor of
// the two ends; bones before it each have the next one as parent (the path climbs towards it),
// bones after it each have the previous one as parent. A plain chain from a root bone to a tip bone
// is common = 0. The solve goes outward from the common ancestor.
//
// The line's joints (joint_refs()) are the points the line passes through: bone heads, and the tails
// at the two ends. The common ancestor contributes the points where the two sides attach to it
// (the first side's attach point and the second's), or, at an end of the line, its own head or tail.
struct ChainRest {
  // #n rest matrices in armature space (Blender's Bone.matrix_local: columns X, Y, Z axes, the
  // bone points along +Y, translation = head).
  std::vector<Mat4> rest_as;
  std::vector<double> length;  // #n rest lengths (Bone.length)
  // Per bone, about its parent (for the common ancestor: about its parent outside the line). Empty
  // inherit_rotation / local_location / connected mean Blender's defaults (true, true, false).
  std::vector<InheritScale> inherit_scale;
  std::vector<bool> inherit_rotation;  // Bone.use_inherit_rotation
  std::vector<bool> local_location;    // Bone.use_local_location
  std::vector<bool> connected;         // Bone.use_connect: only the common ancestor's matters (its head
                                       // is then fixed to its parent); other bones get the location
                                       // that puts their head on the line
  int common = 0;
  // The common ancestor's parent outside the line, if any: its pose and rest matrices (armature
  // space), taken as fixed for the whole bake. Identity when it has no parent.
  Mat4 root_parent_pose_as = Mat4::Identity();
  Mat4 root_parent_rest_as = Mat4::Identity();
  // Where the joints sit along the line: by rest length from the start (false, the default [R]),
  // or evenly, joint j at j / (J - 1) whatever the bones' lengths.
  bool even_joints = false;
  BoneStretch bone_stretch = BoneStretch::kStretch;

  // A joint of the line: a point fixed in a bone's rest frame (relative to its head).
  struct JointRef {
    int bone = 0;
    bool tail = false;  // the bone's tail, else its head
  };

  int bone_count() const { return static_cast<int>(rest_as.size()); }
  int parent_of(int bone) const { return bone < common ? bone + 1 : (bone > common ? bone - 1 : -1); }
  // Throws std::invalid_argument with the reason when the line is unusable.
  void validate() const;
  // The #J joints in line order (coincident neighbours merged).
  std::vector<JointRef> joint_refs() const;
  // #J rest joints in armature space.
  Points3 joints_as() const;
  // #J joint parameters along the line: rest length from the start over the line's length, or
  // j / (J - 1) with even_joints.
  Eigen::VectorXd joint_parameters() const;
};

// The matched line at one frame.
struct ChainPose {
  std::vector<Mat4> pose_as;       // #n bone pose matrices in armature space (Blender's PoseBone.matrix)
  std::vector<Quat> rotation_as;   // #n bone orientations in armature space (pose_as without its scale)
  std::vector<double> stretch;     // #n scale of each bone's part of the line (1 in rigid mode)
  Points3 joints_as;               // #J joints in armature space
  // Blender's local channels (PoseBone.location, rotation_quaternion, scale) giving that pose.
  std::vector<Vec3> location;
  std::vector<Quat> rotation;
  std::vector<Vec3> scale;
  int fallbacks = 0;     // bones that could not reach their target (seen end-on): kept unswung
  int out_of_reach = 0;  // rigid mode: bones whose target ray lies beyond their length
};

// Solves the line for targets at one frame, in closed form (no iterations).
// targets_vp: #J view-plane targets, one per joint (joint_refs()).
// The common ancestor is placed with its first line point on the ray through its target at its
// carried depth (unless connected to its parent: then its head stays). Then, outward, each bone
// turns about the viewing ray through its head (for an orthographic camera: about the view
// direction, as in the paper) and stretches along its axis so that its next joint lands on the ray
// through its target: the joint projects exactly onto the target. The turn and stretch are solved
// in the bone's own parent space (Blender's rotscale matrix), so any inherit mode, inherited
// rotation or not, and any affine armature transform keep the landing exact; where that space is a
// similarity (no inherited uneven scale, a similarity object transform) the turn is a turn about
// the viewing ray in world space too, leaving the bone's depth component unchanged up to the
// stretch (in orthographic views the stretch is then the paper's a_i(t) / a_i(0)).
ChainPose solve_chain(const ChainRest& chain, const Mat4& world_from_armature, const Camera& camera,
                      const Points2& targets_vp);

// Blender's parent transform of a bone (BKE_bone_parent_transform_calc_from_matrices): the
// matrices that take its local channels to armature space.
struct ParentTransform {
  Mat4 rotscale = Mat4::Identity();
  Mat4 loc = Mat4::Identity();
  Vec3 post_scale = Vec3::Ones();
  // PoseBone.matrix from channels: rotscale * T R S, translation loc * location, then post_scale.
  Mat4 apply(const Vec3& location, const Quat& rotation, const Vec3& scale) const;
};

// A body line prepared for many frames: validated once, its joints and the bones' rest offsets
// worked out once. solve() and forward_kinematics() are solve_chain() and forward_kinematics().
class ChainSolver {
 public:
  explicit ChainSolver(ChainRest chain);  // throws std::invalid_argument as ChainRest::validate()
  const ChainRest& chain() const { return chain_; }
  const std::vector<ChainRest::JointRef>& joint_refs() const { return refs_; }
  ChainPose solve(const Mat4& world_from_armature, const Camera& camera, const Points2& targets_vp) const;
  // The root's parent moved (a line on a moving parent: one pose per frame): what depends on it
  // worked out again, the rest kept (cheaper than a new solver per frame).
  void set_root_parent_pose(const Mat4& root_parent_pose_as);
  // The same into *pose, reusing its storage (a solve per frame then allocates nothing). Without
  // orientations, pose->rotation_as is left as it was (a bake needs only the channels and joints).
  void solve(const Mat4& world_from_armature, const Camera& camera, const Points2& targets_vp, ChainPose* pose,
             bool orientations = true) const;
  void forward_kinematics(const std::vector<Vec3>& location, const std::vector<Quat>& rotation,
                          const std::vector<Vec3>& scale, std::vector<Mat4>* pose_as, Points3* joints_as) const;

  // A bone's pose as forward kinematics gives it: PoseBone.matrix's 3x3 part and translation.
  struct BonePose {
    Mat3 lin;
    Vec3 t;
  };
  // forward_kinematics() on 3x3 parts and translations, from one row of a bake's channels
  // (channels[10 i ..]: bone i's quaternion w x y z, scale, location): each bone's pose into
  // *poses (resized; its storage reused) and the #J joints into *joints_as. The same as
  // forward_kinematics() to rounding: the common ancestor's parent transform is worked out once
  // (its parent is fixed), NONE under a parent with orthogonal columns takes none_frame_fast's
  // short path (sheared parents and the other modes Blender's general one), quaternions are
  // normalised within their matrix (zero: no turn).
  void forward_kinematics(const double* channels, std::vector<BonePose>* poses, Points3* joints_as) const;

 private:
  // The bone's parent transform, its parent posed as pose_as says (outside the line: fixed).
  ParentTransform parent_of(int bone, const std::vector<Mat4>& pose_as) const;

  // Per bone, what every frame's solve reads of the rest pose (worked out once).
  struct BoneRest {
    Mat3 offs_lin;              // the rest offset from the parent (parent rest^-1 rest): 3x3 part,
    Vec3 offs_t;                // its translation,
    Mat3 offs_lin_inverse;      // and offs_lin^-1
    Vec3 segment_l;             // bone-local: a side bone's segment, to the next bone's head or its tail
    double segment_length = 0;  // |segment_l|
    bool along = true;          // segment_l runs mostly along the bone's Y (the stretch scales the bone)
    int segment_joint = -1;     // the joint the segment ends at (-1: none)
    InheritScale inherit = InheritScale::kFull;
    bool inherit_rotation = true, local_location = true;
  };
  struct Frame;  // a bone's parent transform as the solve uses it (chain.cpp)
  Frame frame_of(int bone, const std::vector<Mat4>& pose_as) const;

  ChainRest chain_;
  std::vector<ChainRest::JointRef> refs_;
  std::vector<int> head_joint_, tail_joint_;  // joint index of each bone's head and tail, or -1
  std::vector<Mat4> rest_inverse_;            // rest_as^-1 per bone
  std::vector<Mat4> offs_;                    // parent rest^-1 * rest per bone
  std::vector<BoneRest> bone_rest_;
  Mat3 root_parent_inverse_;  // root_parent_pose_as^-1, 3x3 part
  // The common ancestor's parent transform (its parent is fixed): rotscale's 3x3 part, post
  // scale, and loc.
  Mat3 root_rotscale_, root_loc_lin_;
  Vec3 root_post_scale_, root_loc_t_;
};

// Blender's pose of the line from local channels (#n each): PoseBone.matrix per bone (armature
// space) and the #J joints, as Blender evaluates them (quaternions normalised first).
void forward_kinematics(const ChainRest& chain, const std::vector<Vec3>& location, const std::vector<Quat>& rotation,
                        const std::vector<Vec3>& scale, std::vector<Mat4>* pose_as, Points3* joints_as);

ParentTransform parent_transform(const Mat4& parent_pose_as, const Mat4& parent_rest_as, const Mat4& rest_as,
                                 InheritScale inherit, bool inherit_rotation, bool local_location);

// Blender's local channels for a bone whose armature-space pose is pose_as, given the parent's
// pose and rest matrices (identity for no parent) and the bone's own rest matrix: the inverse of
// ParentTransform::apply, as Blender's BKE_armature_mat_pose_to_bone and mat4_to_loc_rot_size.
void local_channels(const Mat4& parent_pose_as, const Mat4& parent_rest_as, const Mat4& rest_as,
                    InheritScale inherit, const Mat4& pose_as, Vec3* location, Quat* rotation, Vec3* scale,
                    bool inherit_rotation = true, bool local_location = true);

namespace detail {
// Pieces of the solve, exposed for tests.

// The rotation by the angle atan2(s, c) about the unit axis, as Eigen's AngleAxis gives it (w >= 0),
// worked out from the cosine and sine directly (no atan2, no sin / cos). c and s need not be
// normalised; (0, 0) (or non-finite) gives the identity.
Quat turn_about(const Vec3& axis, double c, double s);
// The same with r = |(c, s)| known (as the solve knows it, to rounding).
Quat turn_about(const Vec3& axis, double c, double s, double r);

// The solve's short path for a bone that inherits its parent's rotation but not its scale
// (InheritScale::kNone, as a bake's children do), taken where the parent pose's columns are
// orthogonal (their cosines within 1e-14): rotscale as parent_transform gives it, and to_parent =
// rotscale^-1 without a general inverse. parent_pose: the parent's pose, 3x3 part; offs_lin: the
// 3x3 part of the bone's rest offset from its parent, and its inverse. False (nothing written):
// the general path is needed.
bool none_frame_fast(const Mat3& parent_pose, const Mat3& offs_lin, const Mat3& offs_lin_inverse, Mat3* rotscale,
                     Mat3* to_parent);
}  // namespace detail

}  // namespace sts
