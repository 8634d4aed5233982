// The chain-of-thought narrative of an instruction, from each provider the config can name:
// the built-in decomposer, a cache file written from its answers, and (when a chat-completions
// server is given as the first argument, e.g. http://127.0.0.1:8080) an LLM, with the
// decomposer as its fallback.
#include <cavla_core/narrative.hpp>
#include <cstdio>
#include <filesystem>

int main(int argc, char** argv) {
  const std::string instruction = "Place both the sugar box and the soda can in the green area";
  cavla::Decomposer decomposer;
  const cavla::Narrative n = decomposer.narrate(instruction);
  std::printf("decomposer: %s\n", n.text().c_str());

  const std::string cache = (std::filesystem::temp_directory_path() / "cavla_narratives.yaml").string();
  cavla::CacheNarrator::write(cache, {n});
  cavla::CacheNarrator cached(cache);
  std::printf("cache (%zu entries): %s\n", cached.size(), cached.narrate(instruction).text().c_str());
  const cavla::Narrative miss = cached.narrate("open the microwave");
  std::printf("cache miss: %s\n  warning: %s\n", miss.text().c_str(), miss.warnings.front().c_str());

  if (argc > 1) {
    cavla::LlmOptions options;
    options.base_url = argv[1];
    options.timeout_s = 5.0;
    cavla::LlmNarrator llm(options);
    const cavla::Narrative answer = llm.narrate(instruction, {{"sugar box", "soda can"}, {"green area"}});
    std::printf("llm (%s): %s\n", answer.source.c_str(), answer.text().c_str());
    for (const auto& w : answer.warnings) std::printf("  warning: %s\n", w.c_str());
  }
  return 0;
}
