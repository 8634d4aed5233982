#pragma once
/// @file policy_config.hpp
/// What the policy is made of and how it is trained (configs/train/*.yaml), the word-level
/// tokenizer, and the action and proprioception encodings with their q01/q99 normalization.
/// No libtorch here: the command line and the pipeline read these without compiling it.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cavla_common/types.hpp>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "cavla_core/errors.hpp"

namespace cavla {

/// The name a checkpoint gives its copy of ModelOptions::vision_encoder.
inline constexpr const char* kVisionEncoderFile = "vision_encoder.pt";

/// The network's shape. Part of a checkpoint: a checkpoint loads only into the same shape.
struct ModelOptions {
  // --- Tokens.
  int width = 128;  ///< model width D of every token
  int heads = 4;
  int fusion_layers = 4;     ///< bidirectional transformer over all tokens
  int text_layers = 2;       ///< the text encoder's own transformer
  int ffn = 256;             ///< hidden size of the transformers' MLPs
  int max_text_tokens = 64;  ///< narratives are cut to this many words
  int chunk = 8;             ///< K: waypoints decoded in parallel
  /// H: whole chunks the head proposes at once, each with a score; the network returns the
  /// best-scored one. 1: a single chunk regressed with L1, the mean-like answer of every demo
  /// near a state. With H > 1 training moves only the proposal nearest each demo (winner takes
  /// all), so that where demos from nearby states go different ways each way keeps a proposal
  /// of its own instead of their average (ARCHITECTURE.md, "An action head that holds several
  /// answers"). Absent from checkpoints from before it existed: 1.
  int action_hypotheses = 1;
  /// The network predicts each waypoint relative to the current end-effector pose (translation
  /// in the base frame, rotation R_now^T R): targets of millimetres to centimetres that the
  /// normalizer spreads over [-1, 1], instead of absolute poses where a step is a thousandth of
  /// the range. The chunk it returns is absolute either way.
  bool relative_actions = false;
  /// The network reads the end effector's pose and the joints from proprioception (false: the
  /// gripper width only). Without them it must find the gripper, the object and the target in
  /// the cameras: from a fixed start pose, the pose alone predicts the next step of every demo
  /// except at the few steps where the task decides the direction (ARCHITECTURE.md,
  /// "Proprioception and the shortcut").
  bool proprio_pose = true;
  /// The network also reads the TCP's linear velocity (kVelocityDims more proprioception
  /// numbers, tcp_velocity): how far into a move the arm is, which the pose alone cannot tell
  /// apart from rest at the start of a move (ARCHITECTURE.md, "A stall is a ramp from rest").
  bool proprio_velocity = false;
  /// The proprioception numbers the network reads: kProprioDims, plus kVelocityDims with
  /// proprio_velocity.
  int proprio_dims() const;
  // --- Cameras.
  std::vector<std::string> cameras{"agentview", "eye_in_hand"};
  std::string static_camera = "agentview";           ///< the camera whose tokens TA-ROI pools
  int image_size = 128;                              ///< square input, pixels
  int static_grid = 8;                               ///< patch grid of the static camera (= the ROI grid)
  int wrist_grid = 4;                                ///< other cameras' tokens are pooled to this grid
  std::vector<int> vision_channels{16, 32, 64, 96};  ///< stem and three stride-2 residual stages
  /// A TorchScript image encoder in place of the built-in CNN (empty: the built-in one): a
  /// module whose forward maps B x 3 x S x S images in [0, 1] to a B x C x h x w feature map.
  /// Each camera gets its own copy, followed by a learned 1x1 projection to D; its weights train
  /// and are saved with the rest. A checkpoint keeps the file as vision_encoder.pt.
  std::string vision_encoder;
  int depth_points = 128;  ///< N sampled points per camera for the PointNet
  // --- The paper's additions (the ablations switch them off).
  bool use_cot = true;    ///< read the narrative (else the plain instruction)
  bool use_depth = true;  ///< one PointNet token per camera
  bool use_roi = true;    ///< TA-ROI pooling of the static camera's tokens
  /// With TA-ROI, the first `roi_entities` of the task's entities (objects first, then places)
  /// also enter as one token each: where the ROI's mask of that entity is in 3-D (its top face's
  /// centre in the base frame, and that relative to the TCP). 0 = none, as in
  /// checkpoints from before it existed (ARCHITECTURE.md, "3-D entity tokens").
  int roi_entities = 0;
  /// How an entity's position is read from its mask: "top_centre", an object's top face's
  /// centre and a place's free spot (cavla_roi's mask_top_centre_B and free_place_B), or
  /// "mean", the mean of the mask's points (mask_centroid_B), which leans towards the camera.
  /// Training and the loop both read it here; checkpoints from before it existed read "mean"
  /// (ARCHITECTURE.md, "An entity is where its top face is").
  std::string entity_position = "top_centre";
  /// Whether every object entity is read from its last clear view while something in front hides
  /// part of it from the static camera (cavla_roi's ViewHold), as the hand does in the last
  /// steps before a grasp, where the top face read from what is still seen slides 2-4 cm off the
  /// object's axis. false: only a compound's objects outside the current motion are, as in
  /// checkpoints from before it existed. Not part of the architecture: a fine-tuning may change
  /// it (same_network; ARCHITECTURE.md, "An entity hidden by the hand is where it was last seen").
  bool hold_hidden_entities = false;
  /// Whether the network takes entity tokens: only with TA-ROI and roi_entities > 0.
  bool reads_entities() const { return use_roi && roi_entities > 0; }

  nlohmann::json to_json() const;
  /// Throws CoreError naming the field.
  static ModelOptions from_json(const nlohmann::json& j);
  void validate() const;
  bool operator==(const ModelOptions& o) const { return to_json() == o.to_json(); }
  /// Whether the two make the same network, however they read the entities' positions
  /// (entity_position, hold_hidden_entities): the weights of one load into the other.
  bool same_network(const ModelOptions& o) const;
};

struct TrainingOptions {
  int steps = 6000;  ///< optimizer steps
  int batch = 16;
  double lr = 3e-4;  ///< peak learning rate (AdamW)
  double weight_decay = 0.01;
  int warmup_steps = 200;  ///< linear warm-up, then cosine decay to lr_min_ratio * lr
  double lr_min_ratio = 0.05;
  double grad_clip = 1.0;         ///< global gradient-norm clip
  double roi_disable_rate = 0.3;  ///< share of samples trained without ROI pooling (the paper's 30%)
  double val_fraction = 0.1;      ///< demos held out for validation
  int validate_every = 250;       ///< steps between validation passes
  int checkpoint_every = 1000;    ///< steps between checkpoints (also at the end)
  int threads = 2;                ///< libtorch intra-op threads
  std::uint64_t seed = 1;
  // Augmentation of training images.
  int shift_px = 4;                                           ///< random shift (pad and crop)
  double brightness = 0.1, contrast = 0.1, saturation = 0.1;  ///< colour jitter amplitudes
  /// Gaussian noise added to the normalized proprioception (all but the gripper width), in
  /// units of its half-range [-1, 1]: the pose then tells the network roughly where it is but
  /// not which way the demo went.
  double proprio_noise = 0.0;
  /// Gaussian noise on the ROI entities' positions (each axis, m): the deployed detector's
  /// masks are not the recorded segmentation's.
  double entity_noise_m = 0.0;
  /// Share of training samples mirrored across the base frame's xz-plane (y -> -y): both images
  /// flipped left to right, the clouds, poses, joints, ROI grid and entity positions mirrored
  /// with them (mirror_action, mirror_proprio). The bench's scene is symmetric about that plane,
  /// so a mirrored demo of "X to the orange area" shows the orange area on the other side: the
  /// place then has to be found from the instruction, the image and the place token rather than
  /// from the object (ARCHITECTURE.md, "Mirrored samples"). 0: off.
  double mirror_rate = 0.0;
  /// Drop the samples at which the arm stands still and is about to move (is_rest_start):
  /// without velocity in the proprioception they teach the policy that its own states begin
  /// slowly. false keeps them, as every checkpoint before it did.
  bool skip_rest_starts = false;
};

/// One training config file: the model, the training, and where narratives come from.
struct PolicyConfig {
  ModelOptions model;
  TrainingOptions training;
  std::string config_path;
  /// Loads configs/train/*.yaml (every key checked). `cot:` is kept for make_narrator.
  static PolicyConfig load(const std::string& path);
};

/// A word-level vocabulary: lower-case words, "->" as the step separator <step>, unknown
/// words as <unk>. Saved in the checkpoint.
class Tokenizer {
 public:
  static constexpr std::int64_t kPad = 0, kUnk = 1, kCls = 2, kStep = 3;
  Tokenizer();
  /// Every word of `texts` (seen at least `min_count` times) joins the vocabulary.
  static Tokenizer build(const std::vector<std::string>& texts, int min_count = 1);
  /// [<cls>, words...] cut or padded (<pad>) to `length`.
  std::vector<std::int64_t> encode(const std::string& text, int length) const;
  /// The words of a text as the tokenizer splits them.
  static std::vector<std::string> split(const std::string& text);
  std::size_t size() const { return words_.size(); }
  const std::string& word(std::int64_t id) const { return words_.at(static_cast<std::size_t>(id)); }
  nlohmann::json to_json() const;
  static Tokenizer from_json(const nlohmann::json& j);

 private:
  std::vector<std::string> words_;
  std::unordered_map<std::string, std::int64_t> index_;
};

/// Dimensions of one action (a waypoint): xyz (3), 6-D rotation (the first two columns of R),
/// gripper (1).
inline constexpr int kActionDims = 10;
/// Proprioception: TCP xyz (3), 6-D rotation (6), gripper width (1), joints (7).
inline constexpr int kProprioDims = 17;
inline constexpr int kProprioGripperIndex = 9;
/// With ModelOptions::proprio_velocity, after those: the TCP's linear velocity in the base
/// frame (3), m/s.
inline constexpr int kVelocityDims = 3;
/// The TCP's linear velocity as the policy reads it, the same in training and deployment: the
/// backward difference of its position over the last control step, (p_BE - p_BE_before) / dt_s,
/// in m/s. Zero when dt_s is not in (0, 2.5 period_s]: the first step of a rollout (which the
/// demos start at rest), a clock that went back, or a gap of several steps.
Eigen::Vector3f tcp_velocity(const Eigen::Vector3d& p_BE_before, const Eigen::Vector3d& p_BE, double dt_s,
                             double period_s);

/// Features of one ROI entity token: its position p_B, centred and scaled to the workspace
/// ((p_B - (0.5, 0, 0.25) m) / 0.25 m), then p_B - p_BE in decimetres, then 1 (present).
/// An entity not seen at this step is all zeros.
inline constexpr int kEntityDims = 7;
Eigen::Matrix<float, kEntityDims, 1> encode_entity(const std::optional<Eigen::Vector3f>& p_B,
                                                   const Eigen::Vector3f& p_BE);

/// One waypoint as its 10 numbers, and back (the rotation re-orthonormalized, the gripper binarized at 0.5).
Eigen::Matrix<float, kActionDims, 1> encode_waypoint(const Eigen::Isometry3d& X_BE, double gripper);
Waypoint decode_waypoint(const Eigen::Matrix<float, kActionDims, 1>& a, double time_from_start_s);
/// The action of waypoint `X_BW` relative to the current pose `X_BE` (ModelOptions::relative_actions):
/// [p_W - p_E; the first two columns of R_E^T R_W; gripper].
Eigen::Matrix<float, kActionDims, 1> encode_relative_waypoint(const Eigen::Isometry3d& X_BE,
                                                              const Eigen::Isometry3d& X_BW, double gripper);
/// The inverse: the absolute waypoint of a relative action taken at pose `X_BE`.
Waypoint decode_relative_waypoint(const Eigen::Isometry3d& X_BE, const Eigen::Matrix<float, kActionDims, 1>& a,
                                  double time_from_start_s);
/// The policy's proprioception vector. Throws CoreError naming the element when one is NaN or
/// infinite, and on a joint count other than 7.
Eigen::Matrix<float, kProprioDims, 1> encode_proprio(const Eigen::Isometry3d& X_BE, double gripper_width_m,
                                                     const Eigen::VectorXd& q);

/// The proprioception the network of `model` reads (ModelOptions::proprio_dims numbers):
/// encode_proprio, then with proprio_velocity the TCP's linear velocity `v_BE_m_s` (tcp_velocity).
Eigen::VectorXf proprio_features(const ModelOptions& model, const Eigen::Isometry3d& X_BE, double gripper_width_m,
                                 const Eigen::VectorXd& q, const Eigen::Vector3f& v_BE_m_s);

/// An action (absolute or relative waypoint) mirrored across the base frame's xz-plane: p_y
/// negated and the rotation R -> M R M with M = diag(1, -1, 1), which is again a rotation (the
/// mirror image of the hand, whose fingers are symmetric about their own xz-plane). The gripper
/// is unchanged. Mirroring twice gives the action back.
Eigen::Matrix<float, kActionDims, 1> mirror_action(const Eigen::Matrix<float, kActionDims, 1>& a);
/// Proprioception mirrored the same way: the TCP pose as mirror_action, the gripper width kept,
/// and the Panda's joints mirrored so that they reach the mirrored TCP pose: q1, q3 and q5
/// negated, q2, q4 and q6 kept, q7 -> pi/2 - q7 (the hand is mounted at -pi/4 on the flange).
Eigen::Matrix<float, kProprioDims, 1> mirror_proprio(const Eigen::Matrix<float, kProprioDims, 1>& p);
/// Proprioception of any length the network reads (ModelOptions::proprio_dims): the first
/// kProprioDims as mirror_proprio, a velocity after them with v_y negated.
Eigen::VectorXf mirror_proprio(const Eigen::VectorXf& p);

/// Per-dimension q01 / q99 bounds: x -> 2 (x - q01) / (q99 - q01) - 1, so the training data
/// spans [-1, 1]. Dimensions whose range is degenerate keep a unit range.
struct Normalizer {
  Eigen::VectorXf q01, q99;
  static Normalizer fit(const Eigen::MatrixXf& rows);  ///< one sample per row
  Eigen::VectorXf normalize(const Eigen::VectorXf& x) const;
  Eigen::VectorXf denormalize(const Eigen::VectorXf& y) const;
  nlohmann::json to_json() const;
  static Normalizer from_json(const nlohmann::json& j);
};

}  // namespace cavla
