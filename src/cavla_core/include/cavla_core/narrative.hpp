#pragma once
/// @file narrative.hpp
/// Chain-of-thought narrative instructions: the task instruction rewritten, once per task and
/// before the rollout, into the steps the policy reads ("locate the ketchup -> grasp the ketchup
/// -> lift -> move over the basket -> lower -> release"). One interface, three providers:
/// a cache file precomputed offline, a built-in deterministic decomposer, and a client for an
/// OpenAI-compatible chat-completions endpoint. Any instruction gets a narrative: an unseen task
/// never raises.
///
/// @code
///   cavla::Decomposer decomposer;
///   const cavla::Narrative n = decomposer.narrate("put the soda can in the green area");
///   // n.steps: locate the soda can, grasp the soda can, lift, move over the green area, lower, release
///   // n.text(): "locate the soda can -> grasp the soda can -> ... -> release"
/// @endcode

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>
#include "cavla_core/errors.hpp"

namespace cavla {

/// What the scene has, when known: the phrases of the instruction's entities (cavla_roi's
/// extractor gives them). Without it the decomposer finds the phrases itself.
struct NarrativeContext {
  std::vector<std::string> objects;    ///< e.g. "soda can"
  std::vector<std::string> locations;  ///< e.g. "green area"
};

struct Narrative {
  std::string instruction;
  std::vector<std::string> steps;
  std::string source;                 ///< "cache", "decomposer" or "llm"
  std::vector<std::string> warnings;  ///< e.g. the server was down and the decomposer answered

  /// The steps joined by " -> ": what the policy's text encoder reads.
  std::string text() const;

  /// The narrative cut before each "locate ..." step after the first: one narrative per motion
  /// of a compound ("place both the X and the Y in Z" gives X's six steps, then Y's), each with
  /// this instruction, source and no warnings. One with a single motion (or no "locate" step)
  /// gives itself. The deployed loop feeds a policy trained on single motions one at a time.
  std::vector<Narrative> subtasks() const;
};

class NarrativeProvider {
 public:
  virtual ~NarrativeProvider() = default;
  virtual Narrative narrate(const std::string& instruction, const NarrativeContext& context = {}) = 0;
  virtual const char* name() const = 0;
};

/// The built-in decomposer of pick, place, put, move, open, close, turn on / off, push and
/// compound ("both", "and", "then") instructions. Deterministic. An instruction it does not
/// recognize still gets a generic narrative (locate, approach, do it, retreat) and a warning.
class Decomposer : public NarrativeProvider {
 public:
  Narrative narrate(const std::string& instruction, const NarrativeContext& context = {}) override;
  const char* name() const override { return "decomposer"; }
};

/// A YAML file of instruction -> steps, precomputed offline as in the paper:
///   narratives:
///     - {instruction: "pick up the ketchup and place it in the basket", steps: [locate the ketchup, ...]}
/// Lookups ignore case and spacing. A miss is answered by `fallback` (the decomposer by default)
/// with a warning, never an exception.
class CacheNarrator : public NarrativeProvider {
 public:
  /// Throws ConfigError on a malformed file.
  explicit CacheNarrator(const std::string& path, std::unique_ptr<NarrativeProvider> fallback = nullptr);
  Narrative narrate(const std::string& instruction, const NarrativeContext& context = {}) override;
  const char* name() const override { return "cache"; }
  std::size_t size() const { return table_.size(); }
  /// Every entry, by normalized instruction.
  std::vector<Narrative> entries() const;
  /// Writes narratives as a cache file (what `narrate` of another provider gave).
  static void write(const std::string& path, const std::vector<Narrative>& narratives);

 private:
  std::map<std::string, std::vector<std::string>> table_;
  std::unique_ptr<NarrativeProvider> fallback_;
};

struct LlmOptions {
  std::string base_url = "http://127.0.0.1:8080";  ///< the server; the client POSTs {base_url}/v1/chat/completions
  std::string model = "default";                   ///< the "model" field of the request
  std::optional<std::string> api_key_env;          ///< environment variable holding a bearer token
  double timeout_s = 10.0;                         ///< per attempt (connect, read and write)
  int retries = 2;                                 ///< further attempts after a failed one
  double retry_backoff_s = 0.5;                    ///< wait before each retry, doubled each time
  double temperature = 0.0;
  int max_tokens = 256;
  /// Answers are kept here across runs (a cache file, written after each new answer).
  std::optional<std::string> cache_path;
};

/// An instruction in lower case with single spaces and no punctuation: the key of every cache.
std::string normalized_instruction(const std::string& instruction);

/// The prompt the llm provider sends, after the paper's structure: a role, few-shot examples,
/// the constraint, the task, and "Steps:". The project's own words.
struct ChatPrompt {
  std::string system, user;
};
ChatPrompt narrative_prompt(const std::string& instruction, const NarrativeContext& context);

/// Steps from an answer: one per line or separated by "->", with numbering and bullets removed.
std::vector<std::string> parse_steps(const std::string& answer);

/// A client for an OpenAI-compatible chat-completions endpoint (llama.cpp server, vLLM, Ollama,
/// a hosted API). Answers are cached in memory (and in cache_path); when the server cannot be
/// reached or answers badly after the retries, the decomposer answers, with a warning.
class LlmNarrator : public NarrativeProvider {
 public:
  explicit LlmNarrator(LlmOptions options);
  ~LlmNarrator() override;
  Narrative narrate(const std::string& instruction, const NarrativeContext& context = {}) override;
  const char* name() const override { return "llm"; }
  /// Requests sent so far (cache hits send none).
  int requests_sent() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The provider a config's `cot:` block names: {provider: decomposer} | {provider: cache,
/// path: F} | {provider: llm, base_url, model, timeout_s, retries, cache_path, api_key_env}.
/// Relative paths are read from `base_dir`. Throws ConfigError naming the key.
class ConfigNode;
std::unique_ptr<NarrativeProvider> make_narrator(const ConfigNode& cot, const std::string& base_dir = ".");

}  // namespace cavla
