#include "cavla_sim/suite.hpp"

#include <algorithm>
#include <cavla_common/config.hpp>
#include <filesystem>

#include "cavla_sim/errors.hpp"

namespace cavla {

Suite Suite::load(const std::string& path) {
  const ConfigNode root = ConfigNode::load_file(path);
  const std::filesystem::path dir = std::filesystem::path(path).parent_path();
  auto resolve = [&](const ConfigNode& n, const std::string& key) {
    const std::filesystem::path p = (dir / n.get<std::string>(key)).lexically_normal();
    if (!std::filesystem::exists(p)) n.fail(key, "'" + p.string() + "' does not exist");
    return p.string();
  };
  Suite s;
  s.path = path;
  s.name = root.get<std::string>("name");
  s.robot_path = resolve(root, "robot");
  s.cameras_path = resolve(root, "cameras");
  s.catalog_path = resolve(root, "catalog");
  const std::filesystem::path tasks_dir = resolve(root, "tasks_dir");
  const int max_steps = root.get_in<int>("max_steps", 1, 100000, 500);
  for (const ConfigNode& n : root.child("tasks").elements()) {
    SuiteTask t;
    t.id = n.get<std::string>("id");
    const std::filesystem::path bddl = tasks_dir / n.get<std::string>("bddl");
    if (!std::filesystem::exists(bddl)) n.fail("bddl", "'" + bddl.string() + "' does not exist");
    t.bddl_path = bddl.string();
    t.kind = n.get_choice("kind", {"single", "compound"});
    t.max_steps = n.get_in<int>("max_steps", 1, 100000, max_steps);
    n.finish();
    for (const auto& other : s.tasks) {
      if (other.id == t.id) n.fail("id", "task id '" + t.id + "' is used twice");
    }
    s.tasks.push_back(t);
  }
  if (s.tasks.empty()) root.fail("tasks", "a suite needs at least one task");
  if (root.has("splits")) {
    for (const ConfigNode& n : root.child("splits").elements()) {
      SuiteSplit split;
      split.name = n.get<std::string>("name");
      for (auto [key, list] :
           {std::pair{"seen", &split.seen}, std::pair{"unseen", &split.unseen}, std::pair{"similar", &split.similar}}) {
        *list = n.get<std::vector<std::string>>(key, {});
        for (const auto& id : *list) {
          if (std::none_of(s.tasks.begin(), s.tasks.end(), [&](const SuiteTask& t) { return t.id == id; })) {
            n.fail(key, "unknown task id '" + id + "'");
          }
        }
      }
      n.finish();
      s.splits.push_back(split);
    }
  }
  root.finish();
  return s;
}

const SuiteTask& Suite::task(const std::string& id) const {
  std::string ids;
  for (const auto& t : tasks) {
    if (t.id == id) return t;
    ids += (ids.empty() ? "" : ", ") + t.id;
  }
  throw SimError("suite '" + name + "' has no task '" + id + "' (it has: " + ids + ")");
}

std::vector<SelectedTask> Suite::select(const std::string& split, int split_index,
                                        const std::vector<std::string>& only) const {
  if (split != "seen" && split != "similar" && split != "unseen" && split != "all") {
    throw SimError("unknown split '" + split + "' (expected seen, similar, unseen or all)");
  }
  const SuiteSplit* s = nullptr;
  if (!splits.empty()) {
    if (split_index < 0 || split_index >= static_cast<int>(splits.size())) {
      throw SimError("suite '" + name + "' has splits 0.." + std::to_string(splits.size() - 1) + ", not " +
                     std::to_string(split_index));
    }
    s = &splits[static_cast<std::size_t>(split_index)];
  } else if (split != "all") {
    throw SimError("suite '" + name + "' has no splits; use --split all");
  }
  for (const auto& id : only) task(id);  // unknown ids are an error
  auto in = [](const std::vector<std::string>& v, const std::string& id) {
    return std::find(v.begin(), v.end(), id) != v.end();
  };
  std::vector<SelectedTask> out;
  for (const auto& t : tasks) {
    if (!only.empty() && !in(only, t.id)) continue;
    std::string label = "other";
    if (s) {
      if (in(s->seen, t.id)) label = "seen";
      if (in(s->unseen, t.id)) label = "unseen";
      if (in(s->similar, t.id)) label = "similar";
    }
    if (split == "all" || label == split) out.push_back({&t, label});
  }
  return out;
}

}  // namespace cavla
