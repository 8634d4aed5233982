#include "cavla_core/policy_config.hpp"

#include <algorithm>
#include <cavla_common/config.hpp>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <map>

#include "cavla_core/narrative.hpp"

namespace cavla {

// --- ModelOptions ---------------------------------------------------------------------------

nlohmann::json ModelOptions::to_json() const {
  return {{"width", width},
          {"heads", heads},
          {"fusion_layers", fusion_layers},
          {"text_layers", text_layers},
          {"ffn", ffn},
          {"max_text_tokens", max_text_tokens},
          {"chunk", chunk},
          {"action_hypotheses", action_hypotheses},
          {"relative_actions", relative_actions},
          {"proprio_pose", proprio_pose},
          {"proprio_velocity", proprio_velocity},
          {"cameras", cameras},
          {"static_camera", static_camera},
          {"image_size", image_size},
          {"static_grid", static_grid},
          {"wrist_grid", wrist_grid},
          {"vision_channels", vision_channels},
          {"vision_encoder", vision_encoder.empty() ? "" : kVisionEncoderFile},
          {"depth_points", depth_points},
          {"use_cot", use_cot},
          {"use_depth", use_depth},
          {"use_roi", use_roi},
          {"roi_entities", roi_entities},
          {"entity_position", entity_position},
          {"hold_hidden_entities", hold_hidden_entities}};
}

ModelOptions ModelOptions::from_json(const nlohmann::json& j) {
  ModelOptions o;
  try {
    o.width = j.at("width");
    o.heads = j.at("heads");
    o.fusion_layers = j.at("fusion_layers");
    o.text_layers = j.at("text_layers");
    o.ffn = j.at("ffn");
    o.max_text_tokens = j.at("max_text_tokens");
    o.chunk = j.at("chunk");
    o.action_hypotheses = j.value("action_hypotheses", 1);    // absent before it existed: one
    o.relative_actions = j.value("relative_actions", false);  // absent before it existed: absolute
    o.proprio_pose = j.value("proprio_pose", true);           // absent before it existed: read
    o.proprio_velocity = j.value("proprio_velocity", false);  // absent before it existed: none
    o.cameras = j.at("cameras").get<std::vector<std::string>>();
    o.static_camera = j.at("static_camera");
    o.image_size = j.at("image_size");
    o.static_grid = j.at("static_grid");
    o.wrist_grid = j.at("wrist_grid");
    o.vision_channels = j.at("vision_channels").get<std::vector<int>>();
    o.vision_encoder = j.value("vision_encoder", std::string());
    o.depth_points = j.at("depth_points");
    o.use_cot = j.at("use_cot");
    o.use_depth = j.at("use_depth");
    o.use_roi = j.at("use_roi");
    o.roi_entities = j.value("roi_entities", 0);                          // absent before it existed: none
    o.entity_position = j.value("entity_position", std::string("mean"));  // absent before it existed
    o.hold_hidden_entities = j.value("hold_hidden_entities", false);      // absent before it existed: only occupants
  } catch (const nlohmann::json::exception& e) {
    throw CoreError(std::string("model options: ") + e.what());
  }
  o.validate();
  return o;
}

int ModelOptions::proprio_dims() const { return kProprioDims + (proprio_velocity ? kVelocityDims : 0); }

bool ModelOptions::same_network(const ModelOptions& o) const {
  ModelOptions read_like_this = o;
  read_like_this.entity_position = entity_position;
  read_like_this.hold_hidden_entities = hold_hidden_entities;
  return read_like_this == *this;
}

void ModelOptions::validate() const {
  auto positive = [](const char* name, int v) {
    if (v < 1) throw CoreError(std::string("model option ") + name + " must be >= 1, got " + std::to_string(v));
  };
  positive("width", width);
  positive("heads", heads);
  positive("fusion_layers", fusion_layers);
  positive("ffn", ffn);
  positive("max_text_tokens", max_text_tokens);
  positive("chunk", chunk);
  if (action_hypotheses < 1 || action_hypotheses > 16) {
    throw CoreError("model option action_hypotheses must be in [1, 16], got " + std::to_string(action_hypotheses));
  }
  positive("static_grid", static_grid);
  positive("wrist_grid", wrist_grid);
  positive("depth_points", depth_points);
  if (roi_entities < 0 || roi_entities > 16) {
    throw CoreError("model option roi_entities must be in [0, 16], got " + std::to_string(roi_entities));
  }
  if (entity_position != "top_centre" && entity_position != "mean") {
    throw CoreError("model option entity_position must be top_centre or mean, got '" + entity_position + "'");
  }
  if (text_layers < 0) throw CoreError("model option text_layers must be >= 0, got " + std::to_string(text_layers));
  if (width % heads != 0) {
    throw CoreError("model option width (" + std::to_string(width) + ") must be a multiple of heads (" +
                    std::to_string(heads) + ")");
  }
  if (vision_channels.size() != 4) {
    throw CoreError("model option vision_channels needs 4 entries (stem and three stages), got " +
                    std::to_string(vision_channels.size()));
  }
  // The CNN halves the image four times.
  if (image_size % 16 != 0 || image_size / 16 < static_grid) {
    throw CoreError("model option image_size (" + std::to_string(image_size) +
                    ") must be a multiple of 16 with image_size / 16 >= static_grid (" + std::to_string(static_grid) +
                    ")");
  }
  if (cameras.empty() || std::find(cameras.begin(), cameras.end(), static_camera) == cameras.end()) {
    throw CoreError("model option static_camera '" + static_camera + "' is not among the cameras");
  }
}

PolicyConfig PolicyConfig::load(const std::string& path) {
  const ConfigNode root = ConfigNode::load_file(path);
  PolicyConfig c;
  c.config_path = path;
  if (root.has("model")) {
    const ConfigNode m = root.child("model");
    ModelOptions& o = c.model;
    o.width = m.get_in<int>("width", 8, 4096, o.width);
    o.heads = m.get_in<int>("heads", 1, 64, o.heads);
    o.fusion_layers = m.get_in<int>("fusion_layers", 1, 48, o.fusion_layers);
    o.text_layers = m.get_in<int>("text_layers", 0, 48, o.text_layers);
    o.ffn = m.get_in<int>("ffn", 8, 16384, o.ffn);
    o.max_text_tokens = m.get_in<int>("max_text_tokens", 4, 1024, o.max_text_tokens);
    o.chunk = m.get_in<int>("chunk", 1, 256, o.chunk);
    o.action_hypotheses = m.get_in<int>("action_hypotheses", 1, 16, o.action_hypotheses);
    o.cameras = m.get<std::vector<std::string>>("cameras", o.cameras);
    o.static_camera = m.get<std::string>("static_camera", o.static_camera);
    o.image_size = m.get_in<int>("image_size", 16, 1024, o.image_size);
    o.static_grid = m.get_in<int>("static_grid", 1, 64, o.static_grid);
    o.wrist_grid = m.get_in<int>("wrist_grid", 1, 64, o.wrist_grid);
    o.vision_channels = m.get<std::vector<int>>("vision_channels", o.vision_channels);
    o.vision_encoder = m.get<std::string>("vision_encoder", "");
    if (!o.vision_encoder.empty()) {
      // Relative to the config file, as every path in a config is.
      const std::filesystem::path file = std::filesystem::path(path).parent_path() / o.vision_encoder;
      if (!std::filesystem::is_regular_file(file)) m.fail("vision_encoder", "no file '" + file.string() + "'");
      o.vision_encoder = file.string();
    }
    o.depth_points = m.get_in<int>("depth_points", 1, 100000, o.depth_points);
    o.use_cot = m.get<bool>("use_cot", o.use_cot);
    o.use_depth = m.get<bool>("use_depth", o.use_depth);
    o.use_roi = m.get<bool>("use_roi", o.use_roi);
    o.relative_actions = m.get<bool>("relative_actions", o.relative_actions);
    o.proprio_pose = m.get<bool>("proprio_pose", o.proprio_pose);
    o.proprio_velocity = m.get<bool>("proprio_velocity", o.proprio_velocity);
    o.roi_entities = m.get_in<int>("roi_entities", 0, 16, o.roi_entities);
    o.entity_position = m.get_choice("entity_position", {"top_centre", "mean"}, o.entity_position);
    o.hold_hidden_entities = m.get<bool>("hold_hidden_entities", o.hold_hidden_entities);
    try {
      o.validate();
    } catch (const CoreError& e) {
      m.fail("", e.what());
    }
  }
  if (root.has("training")) {
    const ConfigNode t = root.child("training");
    TrainingOptions& o = c.training;
    o.steps = t.get_in<int>("steps", 1, 10000000, o.steps);
    o.batch = t.get_in<int>("batch", 1, 4096, o.batch);
    o.lr = t.get_in<double>("lr", 1e-8, 1.0, o.lr);
    o.weight_decay = t.get_in<double>("weight_decay", 0.0, 1.0, o.weight_decay);
    o.warmup_steps = t.get_in<int>("warmup_steps", 0, 10000000, o.warmup_steps);
    o.lr_min_ratio = t.get_in<double>("lr_min_ratio", 0.0, 1.0, o.lr_min_ratio);
    o.grad_clip = t.get_in<double>("grad_clip", 0.0, 1e6, o.grad_clip);
    o.roi_disable_rate = t.get_in<double>("roi_disable_rate", 0.0, 1.0, o.roi_disable_rate);
    o.val_fraction = t.get_in<double>("val_fraction", 0.0, 0.9, o.val_fraction);
    o.validate_every = t.get_in<int>("validate_every", 1, 10000000, o.validate_every);
    o.checkpoint_every = t.get_in<int>("checkpoint_every", 1, 10000000, o.checkpoint_every);
    o.threads = t.get_in<int>("threads", 1, 256, o.threads);
    o.seed = static_cast<std::uint64_t>(t.get_in<int>("seed", 0, 2147483647, static_cast<int>(o.seed)));
    o.shift_px = t.get_in<int>("shift_px", 0, 64, o.shift_px);
    o.brightness = t.get_in<double>("brightness", 0.0, 1.0, o.brightness);
    o.contrast = t.get_in<double>("contrast", 0.0, 1.0, o.contrast);
    o.saturation = t.get_in<double>("saturation", 0.0, 1.0, o.saturation);
    o.proprio_noise = t.get_in<double>("proprio_noise", 0.0, 10.0, o.proprio_noise);
    o.entity_noise_m = t.get_in<double>("entity_noise_m", 0.0, 1.0, o.entity_noise_m);
    o.mirror_rate = t.get_in<double>("mirror_rate", 0.0, 1.0, o.mirror_rate);
    o.skip_rest_starts = t.get<bool>("skip_rest_starts", o.skip_rest_starts);
  }
  if (root.has("cot")) make_narrator(root.child("cot"));  // checks the block now, not mid-training
  root.finish();
  return c;
}

// --- Tokenizer ------------------------------------------------------------------------------

Tokenizer::Tokenizer() {
  for (const char* w : {"<pad>", "<unk>", "<cls>", "<step>"}) {
    index_[w] = static_cast<std::int64_t>(words_.size());
    words_.emplace_back(w);
  }
}

std::vector<std::string> Tokenizer::split(const std::string& text) {
  std::vector<std::string> out;
  std::string cur;
  auto flush = [&] {
    if (!cur.empty()) out.push_back(cur);
    cur.clear();
  };
  for (std::size_t i = 0; i < text.size(); ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (text.compare(i, 2, "->") == 0) {
      flush();
      out.emplace_back("<step>");
      ++i;
    } else if (std::isalnum(c) || c == '\'') {
      cur.push_back(static_cast<char>(std::tolower(c)));
    } else {
      flush();
    }
  }
  flush();
  return out;
}

Tokenizer Tokenizer::build(const std::vector<std::string>& texts, int min_count) {
  std::map<std::string, int> counts;  // sorted: the same texts give the same ids
  for (const auto& t : texts) {
    for (const auto& w : split(t)) ++counts[w];
  }
  Tokenizer tk;
  for (const auto& [w, n] : counts) {
    if (n >= min_count && !tk.index_.count(w)) {
      tk.index_[w] = static_cast<std::int64_t>(tk.words_.size());
      tk.words_.push_back(w);
    }
  }
  return tk;
}

std::vector<std::int64_t> Tokenizer::encode(const std::string& text, int length) const {
  std::vector<std::int64_t> ids(static_cast<std::size_t>(length), kPad);
  if (length == 0) return ids;
  ids[0] = kCls;
  std::size_t k = 1;
  for (const auto& w : split(text)) {
    if (k >= ids.size()) break;
    const auto it = index_.find(w);
    ids[k++] = it == index_.end() ? kUnk : it->second;
  }
  return ids;
}

nlohmann::json Tokenizer::to_json() const { return words_; }

Tokenizer Tokenizer::from_json(const nlohmann::json& j) {
  Tokenizer tk;
  const auto words = j.get<std::vector<std::string>>();
  if (words.size() < 4 || words[0] != "<pad>" || words[1] != "<unk>" || words[2] != "<cls>" || words[3] != "<step>") {
    throw CoreError("tokenizer: the vocabulary does not start with <pad>, <unk>, <cls>, <step>");
  }
  for (std::size_t i = 4; i < words.size(); ++i) {
    tk.index_[words[i]] = static_cast<std::int64_t>(tk.words_.size());
    tk.words_.push_back(words[i]);
  }
  return tk;
}

// --- Actions --------------------------------------------------------------------------------

Eigen::Matrix<float, kActionDims, 1> encode_waypoint(const Eigen::Isometry3d& X_BE, double gripper) {
  Eigen::Matrix<float, kActionDims, 1> a;
  a.head<3>() = X_BE.translation().cast<float>();
  const Eigen::Matrix3d R = X_BE.rotation();
  a.segment<3>(3) = R.col(0).cast<float>();
  a.segment<3>(6) = R.col(1).cast<float>();
  a(9) = static_cast<float>(gripper);
  return a;
}

Waypoint decode_waypoint(const Eigen::Matrix<float, kActionDims, 1>& a, double time_from_start_s) {
  // Gram-Schmidt on the two predicted columns (the 6-D rotation of Zhou et al.).
  Eigen::Vector3d c0 = a.segment<3>(3).cast<double>(), c1 = a.segment<3>(6).cast<double>();
  if (c0.norm() < 1e-9) c0 = Eigen::Vector3d::UnitX();
  c0.normalize();
  c1 -= c0.dot(c1) * c0;
  if (c1.norm() < 1e-9) c1 = c0.unitOrthogonal();
  c1.normalize();
  Eigen::Matrix3d R;
  R.col(0) = c0;
  R.col(1) = c1;
  R.col(2) = c0.cross(c1);
  Waypoint w;
  w.time_from_start_s = time_from_start_s;
  w.X_BE.linear() = R;
  w.X_BE.translation() = a.head<3>().cast<double>();
  w.gripper = a(9) >= 0.5f ? 1.0 : 0.0;
  return w;
}

Eigen::Matrix<float, kActionDims, 1> encode_relative_waypoint(const Eigen::Isometry3d& X_BE,
                                                              const Eigen::Isometry3d& X_BW, double gripper) {
  Eigen::Isometry3d X_rel = Eigen::Isometry3d::Identity();
  X_rel.linear() = X_BE.rotation().transpose() * X_BW.rotation();
  X_rel.translation() = X_BW.translation() - X_BE.translation();  // in the base frame
  return encode_waypoint(X_rel, gripper);
}

Waypoint decode_relative_waypoint(const Eigen::Isometry3d& X_BE, const Eigen::Matrix<float, kActionDims, 1>& a,
                                  double time_from_start_s) {
  Waypoint w = decode_waypoint(a, time_from_start_s);
  const Eigen::Matrix3d R = X_BE.rotation() * w.X_BE.rotation();
  w.X_BE.translation() += X_BE.translation();
  w.X_BE.linear() = R;
  return w;
}

Eigen::Matrix<float, kProprioDims, 1> encode_proprio(const Eigen::Isometry3d& X_BE, double gripper_width_m,
                                                     const Eigen::VectorXd& q) {
  if (q.size() != 7) throw CoreError("proprioception: q has " + std::to_string(q.size()) + " joints, expected 7");
  Eigen::Matrix<float, kProprioDims, 1> p;
  p.head<9>() = encode_waypoint(X_BE, 0.0).head<9>();
  p(kProprioGripperIndex) = static_cast<float>(gripper_width_m);
  p.tail<7>() = q.cast<float>();
  for (int i = 0; i < kProprioDims; ++i) {
    if (!std::isfinite(p(i))) {
      throw CoreError("proprioception: element " + std::to_string(i) + " is " + std::to_string(p(i)) +
                      " (NaN or infinite in the robot state)");
    }
  }
  return p;
}

Eigen::VectorXf proprio_features(const ModelOptions& model, const Eigen::Isometry3d& X_BE, double gripper_width_m,
                                 const Eigen::VectorXd& q, const Eigen::Vector3f& v_BE_m_s) {
  Eigen::VectorXf p(model.proprio_dims());
  p.head<kProprioDims>() = encode_proprio(X_BE, gripper_width_m, q);
  if (model.proprio_velocity) {
    if (!v_BE_m_s.allFinite()) throw CoreError("proprioception: the TCP velocity is NaN or infinite");
    p.tail<kVelocityDims>() = v_BE_m_s;
  }
  return p;
}

Eigen::Vector3f tcp_velocity(const Eigen::Vector3d& p_BE_before, const Eigen::Vector3d& p_BE, double dt_s,
                             double period_s) {
  if (!(dt_s > 0.0) || dt_s > 2.5 * period_s) return Eigen::Vector3f::Zero();
  return ((p_BE - p_BE_before) / dt_s).cast<float>();
}

namespace {
// The 9 pose numbers (p, first two columns of R) of M X M, M = diag(1, -1, 1): p_y -> -p_y,
// column 0 -> M c0, column 1 -> M R M e1 = -M c1.
void mirror_pose9(float* v) {
  v[1] = -v[1];
  v[4] = -v[4];
  v[6] = -v[6];
  v[8] = -v[8];
}
}  // namespace

Eigen::Matrix<float, kActionDims, 1> mirror_action(const Eigen::Matrix<float, kActionDims, 1>& a) {
  Eigen::Matrix<float, kActionDims, 1> m = a;
  mirror_pose9(m.data());
  return m;
}

Eigen::Matrix<float, kProprioDims, 1> mirror_proprio(const Eigen::Matrix<float, kProprioDims, 1>& p) {
  Eigen::Matrix<float, kProprioDims, 1> m = p;
  mirror_pose9(m.data());
  float* q = m.data() + kProprioGripperIndex + 1;
  q[0] = -q[0];
  q[2] = -q[2];
  q[4] = -q[4];
  q[6] = static_cast<float>(M_PI / 2.0) - q[6];
  return m;
}

Eigen::VectorXf mirror_proprio(const Eigen::VectorXf& p) {
  if (p.size() != kProprioDims && p.size() != kProprioDims + kVelocityDims) {
    throw CoreError("mirror_proprio: " + std::to_string(p.size()) + " numbers, expected " +
                    std::to_string(kProprioDims) + " or " + std::to_string(kProprioDims + kVelocityDims));
  }
  Eigen::VectorXf m = p;
  m.head<kProprioDims>() = mirror_proprio(Eigen::Matrix<float, kProprioDims, 1>(p.head<kProprioDims>()));
  if (p.size() > kProprioDims) m(kProprioDims + 1) = -m(kProprioDims + 1);
  return m;
}

Eigen::Matrix<float, kEntityDims, 1> encode_entity(const std::optional<Eigen::Vector3f>& p_B,
                                                   const Eigen::Vector3f& p_BE) {
  Eigen::Matrix<float, kEntityDims, 1> f = Eigen::Matrix<float, kEntityDims, 1>::Zero();
  if (!p_B) return f;
  if (!p_B->allFinite()) throw CoreError("ROI entity position is not finite");
  f.head<3>() = (*p_B - Eigen::Vector3f(0.5f, 0.0f, 0.25f)) / 0.25f;
  f.segment<3>(3) = (*p_B - p_BE) * 10.0f;
  f(6) = 1.0f;
  return f;
}

Normalizer Normalizer::fit(const Eigen::MatrixXf& rows) {
  if (rows.rows() == 0) throw CoreError("normalizer: no samples");
  Normalizer n;
  const Eigen::Index d = rows.cols();
  n.q01.resize(d);
  n.q99.resize(d);
  std::vector<float> col(static_cast<std::size_t>(rows.rows()));
  for (Eigen::Index j = 0; j < d; ++j) {
    for (Eigen::Index i = 0; i < rows.rows(); ++i) col[static_cast<std::size_t>(i)] = rows(i, j);
    std::sort(col.begin(), col.end());
    auto at = [&](double q) {
      return col[static_cast<std::size_t>(std::lround(q * static_cast<double>(col.size() - 1)))];
    };
    n.q01(j) = at(0.01);
    n.q99(j) = at(0.99);
    if (n.q99(j) - n.q01(j) < 1e-6f) {  // a constant dimension: unit range around it
      n.q01(j) -= 0.5f;
      n.q99(j) += 0.5f;
    }
  }
  return n;
}

Eigen::VectorXf Normalizer::normalize(const Eigen::VectorXf& x) const {
  return (2.0f * (x - q01).array() / (q99 - q01).array() - 1.0f).matrix();
}

Eigen::VectorXf Normalizer::denormalize(const Eigen::VectorXf& y) const {
  return (q01.array() + (y.array() + 1.0f) * 0.5f * (q99 - q01).array()).matrix();
}

nlohmann::json Normalizer::to_json() const {
  return {{"q01", std::vector<float>(q01.data(), q01.data() + q01.size())},
          {"q99", std::vector<float>(q99.data(), q99.data() + q99.size())}};
}

Normalizer Normalizer::from_json(const nlohmann::json& j) {
  const auto a = j.at("q01").get<std::vector<float>>(), b = j.at("q99").get<std::vector<float>>();
  if (a.size() != b.size()) throw CoreError("normalizer: q01 and q99 differ in size");
  Normalizer n;
  n.q01 = Eigen::Map<const Eigen::VectorXf>(a.data(), static_cast<Eigen::Index>(a.size()));
  n.q99 = Eigen::Map<const Eigen::VectorXf>(b.data(), static_cast<Eigen::Index>(b.size()));
  return n;
}

}  // namespace cavla
