// The llm narrative provider: an OpenAI-compatible chat-completions client (cpp-httplib).
#include <httplib.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>

#include "cavla_core/narrative.hpp"

namespace cavla {

struct LlmNarrator::Impl {
  LlmOptions options;
  std::string scheme_host_port, path_prefix;
  std::map<std::string, std::vector<std::string>> cache;  // by instruction, as asked
  std::vector<Narrative> cached_narratives;               // the same, for the cache file
  Decomposer fallback;
  int requests = 0;

  /// One request; the steps, or why there are none.
  std::optional<std::vector<std::string>> ask(const ChatPrompt& prompt, std::string& why) {
    httplib::Client client(scheme_host_port);
    const auto timeout =
        std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::duration<double>(options.timeout_s));
    client.set_connection_timeout(timeout);
    client.set_read_timeout(timeout);
    client.set_write_timeout(timeout);
    httplib::Headers headers;
    if (options.api_key_env) {
      const char* key = std::getenv(options.api_key_env->c_str());
      if (key == nullptr) {
        why = "environment variable " + *options.api_key_env + " (api_key_env) is not set";
        return std::nullopt;
      }
      headers.emplace("Authorization", std::string("Bearer ") + key);
    }
    const nlohmann::json body = {
        {"model", options.model},
        {"temperature", options.temperature},
        {"max_tokens", options.max_tokens},
        {"messages", {{{"role", "system"}, {"content", prompt.system}}, {{"role", "user"}, {"content", prompt.user}}}}};
    ++requests;
    const auto res = client.Post(path_prefix + "/v1/chat/completions", headers, body.dump(), "application/json");
    if (!res) {
      why = "no answer from " + options.base_url + " (" + httplib::to_string(res.error()) + ")";
      return std::nullopt;
    }
    if (res->status != 200) {
      why = options.base_url + " answered HTTP " + std::to_string(res->status);
      return std::nullopt;
    }
    try {
      const auto j = nlohmann::json::parse(res->body);
      const std::string content = j.at("choices").at(0).at("message").at("content").get<std::string>();
      auto steps = parse_steps(content);
      if (steps.empty()) {
        why = "the answer had no steps";
        return std::nullopt;
      }
      return steps;
    } catch (const std::exception& e) {
      why = std::string("the answer is not a chat completion (") + e.what() + ")";
      return std::nullopt;
    }
  }
};

LlmNarrator::LlmNarrator(LlmOptions options) : impl_(std::make_unique<Impl>()) {
  if (options.timeout_s <= 0.0 || options.retries < 0 || options.retry_backoff_s < 0.0) {
    throw CoreError("llm narrator: timeout_s must be positive, retries and retry_backoff_s non-negative");
  }
  const auto scheme = options.base_url.find("://");
  if (scheme == std::string::npos ||
      (options.base_url.compare(0, scheme, "http") != 0 && options.base_url.compare(0, scheme, "https") != 0)) {
    throw CoreError("llm narrator: base_url '" + options.base_url + "' is not an http:// or https:// URL");
  }
  const auto slash = options.base_url.find('/', scheme + 3);
  impl_->scheme_host_port = options.base_url.substr(0, slash);
  impl_->path_prefix = slash == std::string::npos ? "" : options.base_url.substr(slash);
  while (!impl_->path_prefix.empty() && impl_->path_prefix.back() == '/') impl_->path_prefix.pop_back();
  if (options.cache_path && std::filesystem::exists(*options.cache_path)) {
    // Earlier runs' answers.
    impl_->cached_narratives = CacheNarrator(*options.cache_path).entries();
    for (const Narrative& n : impl_->cached_narratives) impl_->cache[n.instruction] = n.steps;
  }
  impl_->options = std::move(options);
}

LlmNarrator::~LlmNarrator() = default;

int LlmNarrator::requests_sent() const { return impl_->requests; }

Narrative LlmNarrator::narrate(const std::string& instruction, const NarrativeContext& context) {
  Impl& m = *impl_;
  if (const auto it = m.cache.find(normalized_instruction(instruction)); it != m.cache.end()) {
    Narrative n;
    n.instruction = instruction;
    n.steps = it->second;
    n.source = name();
    return n;
  }
  const ChatPrompt prompt = narrative_prompt(instruction, context);
  std::string why;
  double backoff = m.options.retry_backoff_s;
  for (int attempt = 0; attempt <= m.options.retries; ++attempt) {
    if (attempt > 0) {
      std::this_thread::sleep_for(std::chrono::duration<double>(backoff));
      backoff *= 2.0;
    }
    if (auto steps = m.ask(prompt, why)) {
      Narrative n;
      n.instruction = instruction;
      n.steps = std::move(*steps);
      n.source = name();
      m.cache[normalized_instruction(instruction)] = n.steps;
      if (m.options.cache_path) {
        m.cached_narratives.push_back(n);
        m.cached_narratives.back().instruction = normalized_instruction(instruction);
        CacheNarrator::write(*m.options.cache_path, m.cached_narratives);
      }
      return n;
    }
  }
  Narrative n = m.fallback.narrate(instruction, context);
  n.warnings.insert(n.warnings.begin(), "llm narrator: " + why + " after " + std::to_string(m.options.retries + 1) +
                                            " attempts; the decomposer answered");
  return n;
}

}  // namespace cavla
