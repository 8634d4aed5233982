// cavla task show FILE.bddl    the TaskSpec as JSON
// cavla task list DIR          one line per BDDL file: instruction, objects, goal
#include <algorithm>
#include <cavla_common/errors.hpp>
#include <cavla_common/json.hpp>
#include <cavla_common/task.hpp>
#include <filesystem>
#include <iomanip>
#include <iostream>

#include "cli.hpp"

namespace fs = std::filesystem;

namespace cavla::cli {

void add_task_verbs(CLI::App& app) {
  CLI::App* task = app.add_subcommand("task", "Inspect BDDL task files (LIBERO's task language)");
  task->require_subcommand(1);

  auto show_file = std::make_shared<std::string>();
  auto compact = std::make_shared<bool>(false);
  CLI::App* show = task->add_subcommand(
      "show",
      "Parse a BDDL file and print its TaskSpec as JSON: language, regions (name, target, ranges),\n"
      "fixtures, objects, obj_of_interest, init and goal (tree, text and atoms).");
  show->add_option("file", *show_file, "BDDL file")->required()->check(CLI::ExistingFile);
  show->add_flag("--compact", *compact, "One line of JSON instead of indented output");
  show->callback([show_file, compact] {
    const TaskSpec t = load_bddl(*show_file);
    std::cout << to_json(t).dump(*compact ? -1 : 2) << "\n";
  });

  auto dir = std::make_shared<std::string>();
  auto as_json = std::make_shared<bool>(false);
  CLI::App* list = task->add_subcommand("list", "Summarize every .bddl file in a directory (sorted by name)");
  list->add_option("dir", *dir, "Directory of BDDL files")->required()->check(CLI::ExistingDirectory);
  list->add_flag("--json", *as_json, "JSON list instead of a table");
  list->callback([dir, as_json] {
    std::vector<fs::path> files;
    for (const auto& entry : fs::directory_iterator(*dir)) {
      if (entry.path().extension() == ".bddl") files.push_back(entry.path());
    }
    std::sort(files.begin(), files.end());
    if (files.empty()) throw Error("no .bddl files in '" + *dir + "'");
    nlohmann::json out = nlohmann::json::array();
    for (const auto& f : files) {
      const TaskSpec t = load_bddl(f.string());
      if (*as_json) {
        out.push_back({{"file", f.filename().string()},
                       {"language", t.language},
                       {"objects", t.objects.size()},
                       {"regions", t.regions.size()},
                       {"goal", t.goal.to_string()}});
      } else {
        std::cout << std::left << std::setw(48) << t.language << " " << std::setw(2) << t.objects.size()
                  << " objects  goal " << t.goal.to_string() << "\n";
      }
    }
    if (*as_json) std::cout << out.dump(2) << "\n";
  });
}

}  // namespace cavla::cli
