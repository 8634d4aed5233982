#pragma once
// Checkpoint files (private to cavla_core; libtorch). A checkpoint is a directory:
//   model.json   format, version, model options, tokenizer, normalizers, training record
//   weights.pt   every parameter and buffer but the LoRA adapters (torch archive, by name)
//   adapters.pt  the LoRA adapters, when the model was fine-tuned with them
//   depth.yaml   the depth branch's config the model was trained with

#include <string>
#include <vector>

#include "cavla_core/model.hpp"
#include "cavla_core/policy.hpp"

namespace cavla::core_detail {

inline constexpr const char* kCheckpointFormat = "cavla_policy";
inline constexpr int kCheckpointVersion = 1;

struct Checkpoint {
  ModelOptions model;
  Tokenizer tokenizer;
  Normalizer actions, proprio;
  double period_s = 0.05;
  int lora_rank = 0;
  double lora_alpha = 16.0;
  nlohmann::json training = nlohmann::json::object();
};

/// Writes the directory (creating it). `depth_yaml` is the depth config's text.
void save_checkpoint(const std::string& dir, CavlaNet& net, const Checkpoint& c, const std::string& depth_yaml);
/// A whole text file; throws CoreError naming a file it cannot read.
std::string read_text(const std::string& path);
/// model.json's content.
nlohmann::json checkpoint_json(const CavlaNet& net, const Checkpoint& c);
/// Parses model.json's text (`where` names the checkpoint in errors) and checks format, version
/// and, when `expected` is given, the architecture.
Checkpoint parse_checkpoint(const std::string& text, const std::string& where, const ModelOptions* expected = nullptr);
/// Reads model.json and checks format, version and, when `expected` is given, the architecture.
Checkpoint read_checkpoint_info(const std::string& dir, const ModelOptions* expected = nullptr);
/// A network of the checkpoint's shape with its weights (and adapters when it has them).
CavlaNet load_network(const std::string& dir, const Checkpoint& c);

/// Tensors by name to / from a torch archive. `load_tensors` copies into `into` and throws
/// CoreError naming a missing tensor or a shape mismatch.
void save_tensors(const std::string& path, const std::vector<std::pair<std::string, torch::Tensor>>& tensors);
void load_tensors(const std::string& path, const std::vector<std::pair<std::string, torch::Tensor>>& into);

/// The named parameters and buffers of `net`, without (false) or only (true) the adapters.
std::vector<std::pair<std::string, torch::Tensor>> named_state(CavlaNet& net, bool adapters);

}  // namespace cavla::core_detail
