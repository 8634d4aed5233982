#pragma once
/// @file episode.hpp
/// Episodes in the LIBERO / robomimic HDF5 layout, plus this workspace's additions
/// (depth in metres, segmentation, quaternions, SE(3) waypoints, camera models).
///
/// @code
///   cavla::EpisodeWriter writer("demo.hdf5", info);   // info: EpisodeFileInfo
///   writer.write(episode);                           // episode: cavla::Episode
///   writer.close();
///
///   cavla::EpisodeReader reader("demo.hdf5");
///   cavla::Episode e = reader.read(0);              // e.waypoints is T x 8
/// @endcode
///
/// A genuine LIBERO file has no depth and no waypoints; reading it derives the waypoints from
/// `obs/ee_pos`, `obs/ee_ori` (axis-angle) and `obs/gripper_states` (see derive_waypoints).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cavla_common/types.hpp"

namespace cavla {

/// Row-major matrix, the memory layout of an HDF5 (T, N) dataset.
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// An N-dimensional array in row-major (C) order, for image stacks.
template <typename T>
struct NdArray {
  std::vector<std::size_t> shape;
  std::vector<T> data;

  std::size_t size() const {
    std::size_t n = 1;
    for (auto d : shape) n *= d;
    return shape.empty() ? 0 : n;
  }
  bool operator==(const NdArray& other) const { return shape == other.shape && data == other.data; }
};

/// File-level attributes of group `data`.
struct EpisodeFileInfo {
  std::string env_name;      ///< LIBERO: the environment class name
  std::string problem_info;  ///< JSON with "language_instruction" (LIBERO)
  std::string bddl_file_name;
  std::string bddl_file_content;
  std::string env_args;  ///< JSON (LIBERO)
  int num_demos = 0;     ///< written by EpisodeWriter::close
  // Additions of this workspace (absent in LIBERO files).
  std::vector<CameraModel> cameras;  ///< attribute `cameras`, JSON
  std::string instruction;           ///< LIBERO files: problem_info.language_instruction
  std::string cot;                   ///< chain-of-thought narrative, steps joined by " -> "
  std::string task_id;
  /// Writing only: store depth rounded to 10^-d m with HDF5's scale-offset filter (4 = 0.1 mm,
  /// a third of the size); lossless when empty. Readers need not know.
  std::optional<int> depth_decimals;
};

/// One demonstration or rollout: group `data/demo_<i>`. Low-dimensional arrays are T x N.
struct Episode {
  std::string name;  ///< "demo_<i>"

  RowMatrixXd actions;              ///< T x 7, delta EE action + gripper in [-1, 1] (LIBERO)
  RowMatrixXd robot_states;         ///< T x 9: gripper qpos (2), EE pos (3), EE quat xyzw (4)
  Eigen::VectorXd rewards;          ///< T
  std::vector<std::uint8_t> dones;  ///< T

  // obs/
  RowMatrixXd joint_states;    ///< T x 7, rad (empty when the recording has no arm)
  RowMatrixXd gripper_states;  ///< T x 2, finger positions, m
  RowMatrixXd ee_pos;          ///< T x 3, m
  RowMatrixXd ee_ori;          ///< T x 3, axis-angle, rad
  RowMatrixXd ee_states;       ///< T x 6, pos + axis-angle
  RowMatrixXd ee_quat;         ///< T x 4, wxyz (workspace addition)

  /// T x 8: absolute xyz + wxyz + gripper (0 open, 1 closed): the SE(3) action the policy
  /// learns. Derived on read when the file has none (see `waypoints_derived`).
  RowMatrixXd waypoints;
  bool waypoints_derived = false;

  std::map<std::string, NdArray<std::uint8_t>> rgb;           ///< camera -> (T, H, W, 3)
  std::map<std::string, NdArray<float>> depth;                ///< camera -> (T, H, W), metres
  std::map<std::string, NdArray<std::int32_t>> segmentation;  ///< camera -> (T, H, W)

  std::optional<bool> success;
  std::optional<std::uint64_t> seed;

  /// Number of steps T (rows of `actions`).
  int length() const { return static_cast<int>(actions.rows()); }
};

/// The recorded TCP pose X_BE at `step` (the `waypoints` row). Throws InvalidArgument when the
/// step is out of range.
Eigen::Isometry3d recorded_pose(const Episode& e, int step);
/// Camera `name` of a recording at `step`: its model from the file's `cameras`, a wrist
/// camera's X_BC following the recorded TCP pose (waypoints). Throws InvalidArgument naming
/// the cameras the file has, or the step range.
CameraModel recorded_camera(const EpisodeFileInfo& info, const Episode& e, const std::string& name, int step);
/// The RGB-D frame (and segmentation when recorded) of `camera` at `step`; the depth image is
/// empty when the recording has none (genuine LIBERO files). Throws InvalidArgument when the
/// recording has no image of that camera or the step is out of range.
RgbdFrame recorded_frame(const Episode& e, const std::string& camera, int step);

/// A dataset under `data/demo_<i>` as listed by EpisodeReader::keys.
struct DatasetEntry {
  std::string key;  ///< path relative to the demo, e.g. "obs/agentview_rgb"
  std::vector<std::size_t> shape;
  std::string dtype;  ///< "uint8", "int32", "float32", "float64", ...
};

/// Sizes the low-dimensional arrays of a recording of T steps: actions (zeros), robot_states,
/// rewards (zeros), dones (zeros), gripper_states, ee_*, waypoints, and joint_states with
/// `joints` columns (none when 0).
void resize_steps(Episode& e, Eigen::Index T, int joints);

/// Fills step t from the end-effector pose, the two finger positions (m) and the gripper
/// command (0 open, 1 closed): robot_states, gripper_states, ee_pos, ee_ori, ee_states, ee_quat
/// and waypoints. Quaternions are stored with w >= 0.
void set_step(Episode& e, Eigen::Index t, const Eigen::Isometry3d& X_BE, const Eigen::Vector2d& fingers_m,
              double gripper);

/// LIBERO's delta actions from the recorded poses: the motion to the next step normalized by
/// the OSC controller's per-step maxima (0.05 m, 0.5 rad) and clipped to [-1, 1], and the
/// gripper as -1 open / +1 closed (from the waypoints' gripper column). The last step does not move.
void set_delta_actions(Episode& e);

/// Derives waypoints [xyz, wxyz, gripper] from EE positions, axis-angle orientations and
/// finger positions. The gripper is "closed" from the step the fingers start closing until
/// they start opening again: a grasped object stops the fingers short of zero width, so a
/// width threshold would call a full grasp "open". Motion below 0.1 mm per step is ignored.
RowMatrixXd derive_waypoints(const RowMatrixXd& ee_pos, const RowMatrixXd& ee_ori, const RowMatrixXd& gripper_states);

/// Writes an episode file. Demos are written as they come; `close` (or the destructor) writes
/// `num_demos`. Images are stored chunked and gzip-compressed.
class EpisodeWriter {
 public:
  /// Creates (truncates) `path`. Throws EpisodeError when it cannot.
  EpisodeWriter(const std::string& path, const EpisodeFileInfo& info);
  ~EpisodeWriter();
  EpisodeWriter(const EpisodeWriter&) = delete;
  EpisodeWriter& operator=(const EpisodeWriter&) = delete;

  /// Writes one demo as `data/<episode.name>` (or `data/demo_<count>` when the name is empty).
  /// Throws EpisodeError when array lengths disagree, naming the key.
  void write(const Episode& episode);
  void close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Reads an episode file lazily, one demo at a time.
class EpisodeReader {
 public:
  /// Opens `path`. Throws EpisodeError when it is not an HDF5 file or has no group `data`.
  explicit EpisodeReader(const std::string& path);
  ~EpisodeReader();
  EpisodeReader(const EpisodeReader&) = delete;
  EpisodeReader& operator=(const EpisodeReader&) = delete;

  const EpisodeFileInfo& info() const;
  /// Demo group names sorted by index (demo_0, demo_1, ..., demo_10).
  const std::vector<std::string>& demo_names() const;
  std::size_t num_demos() const { return demo_names().size(); }

  /// Reads a demo by index or name. Throws EpisodeError naming file, demo and key when a
  /// required key is missing (actions, obs/gripper_states, obs/ee_pos, and obs/ee_ori or
  /// obs/ee_quat) or lengths disagree. obs/joint_states is optional: a recording without an
  /// arm (a free-flying gripper, a hand-held camera) has none.
  Episode read(std::size_t index) const;
  Episode read(const std::string& demo_name) const;

  /// Number of steps of a demo without reading its arrays.
  int length(const std::string& demo_name) const;
  /// Every dataset of a demo with its shape and type.
  std::vector<DatasetEntry> keys(const std::string& demo_name) const;

  const std::string& path() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cavla
