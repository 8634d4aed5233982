// cavla roi entities --bddl FILE | --instruction TEXT [--vocabulary a,b,c]     JSON entities
// cavla bench roi --out F.json                                                  entity extraction time
#include <cavla_common/task.hpp>
#include <cavla_roi/entities.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "cli.hpp"

namespace cavla::cli {
namespace {

std::vector<std::string> split_commas(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string item; std::getline(ss, item, ',');) {
    item.erase(0, item.find_first_not_of(' '));
    item.erase(item.find_last_not_of(' ') + 1);
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

}  // namespace

void add_roi_verbs(CLI::App& app) {
  CLI::App* roi = app.add_subcommand("roi", "Task-aware regions of interest: what an instruction is about");
  roi->require_subcommand(1);
  struct Args {
    std::string bddl, instruction, vocabulary, lexicon = "configs/lexicon.yaml";
  };
  auto a = std::make_shared<Args>();
  CLI::App* entities = roi->add_subcommand(
      "entities",
      "The objects and locations an instruction names, as JSON: {objects, locations, warnings}, each\n"
      "entity with its instance, type, text and character span. With --bddl, the task's instruction and\n"
      "its objects and fixtures (with their initial positions, for 'left', 'back', ...); with\n"
      "--instruction, the --vocabulary names, or noun phrases when none is given.");
  auto* bddl = entities->add_option("--bddl", a->bddl, "BDDL task file")->check(CLI::ExistingFile);
  auto* text = entities->add_option("--instruction", a->instruction, "An instruction");
  bddl->excludes(text);
  entities->add_option("--vocabulary", a->vocabulary, "Comma-separated scene names (with --instruction)")->needs(text);
  entities->add_option("--lexicon", a->lexicon, "Synonyms of types")->capture_default_str()->check(CLI::ExistingFile);
  entities->callback([a] {
    if (a->bddl.empty() && a->instruction.empty()) throw InvalidArgument("give --bddl FILE or --instruction TEXT");
    const EntityExtractor extractor(Lexicon::load(a->lexicon));
    std::string instruction = a->instruction;
    Vocabulary vocabulary = Vocabulary::from_names(split_commas(a->vocabulary));
    if (!a->bddl.empty()) {
      const TaskSpec task = load_bddl(a->bddl);
      instruction = task.language;
      vocabulary = Vocabulary::from_task(task);
    }
    nlohmann::json j = extractor.extract(instruction, vocabulary).to_json();
    j["instruction"] = instruction;
    std::cout << j.dump(2) << "\n";
  });
}

void add_roi_bench_verb(CLI::App& bench) {
  struct Args {
    std::string out = "bench_roi.json", lexicon = "configs/lexicon.yaml";
    std::vector<std::string> dirs = {"test_data/tasks/libero_object", "test_data/tasks/tabletop10"};
    int repeats = 200;
  };
  auto a = std::make_shared<Args>();
  CLI::App* b =
      bench.add_subcommand("roi",
                           "Entity extraction time per instruction (entities_ms) over every BDDL task of the given\n"
                           "directories. Tracking (track_update_ms) joins when cavla_roi's tracker lands.");
  b->add_option("--out", a->out, "Output JSON")->capture_default_str();
  b->add_option("--lexicon", a->lexicon, "Synonyms of types")->capture_default_str()->check(CLI::ExistingFile);
  b->add_option("--tasks", a->dirs, "Directories of BDDL files")->capture_default_str();
  b->add_option("--repeats", a->repeats, "Passes over the tasks")->capture_default_str()->check(CLI::Range(1, 100000));
  b->callback([a] {
    const EntityExtractor extractor(Lexicon::load(a->lexicon));
    std::vector<std::pair<std::string, Vocabulary>> tasks;
    for (const std::string& dir : a->dirs) {
      if (!std::filesystem::is_directory(dir)) throw InvalidArgument("--tasks: no directory '" + dir + "'");
      for (const auto& f : std::filesystem::directory_iterator(dir)) {
        if (f.path().extension() != ".bddl") continue;
        const TaskSpec t = load_bddl(f.path().string());
        tasks.emplace_back(t.language, Vocabulary::from_task(t));
      }
    }
    if (tasks.empty()) throw InvalidArgument("--tasks: no BDDL files");
    std::vector<double> ms;
    std::size_t entities = 0;
    for (int r = 0; r < a->repeats; ++r) {
      for (const auto& [instruction, vocabulary] : tasks) {
        const auto t0 = std::chrono::steady_clock::now();
        const Entities e = extractor.extract(instruction, vocabulary);
        ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        entities += e.objects.size() + e.locations.size();
      }
    }
    nlohmann::json m = stats(ms);
    m["instructions"] = tasks.size();
    m["entities_per_instruction"] = static_cast<double>(entities) / static_cast<double>(ms.size());
    const nlohmann::json out = {{"bench", "roi"}, {"machine", machine_json()}, {"metrics", {{"entities_ms", m}}}};
    std::ofstream(a->out) << out.dump(2) << "\n";
    std::cout << out.dump(2) << "\n";
  });
}

}  // namespace cavla::cli
