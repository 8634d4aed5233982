#pragma once
/// @file suite.hpp
/// A task suite (configs/suites/*.yaml): BDDL tasks, the robot, cameras and object catalog they
/// run with, and seeded seen / unseen / similar splits.

#include <string>
#include <vector>

namespace cavla {

struct SuiteTask {
  std::string id;
  std::string bddl_path;  ///< resolved, absolute or relative to the working directory
  std::string kind;       ///< "single" or "compound"
  int max_steps = 500;    ///< control steps at 20 Hz
};

struct SuiteSplit {
  std::string name;
  std::vector<std::string> seen, unseen, similar;  ///< task ids
};

/// A task chosen for an evaluation, with the split it counts for.
struct SelectedTask {
  const SuiteTask* task = nullptr;
  std::string split;  ///< "seen", "similar", "unseen", or "other" (in no list of the split)
};

struct Suite {
  std::string name;
  std::string path;
  std::string robot_path, cameras_path, catalog_path;  ///< resolved
  std::vector<SuiteTask> tasks;
  std::vector<SuiteSplit> splits;

  /// Loads and validates a suite: every key checked, every BDDL file and config present, every
  /// split naming known tasks. Throws ConfigError naming the file and key.
  static Suite load(const std::string& path);
  const SuiteTask& task(const std::string& id) const;  ///< throws SimError listing the ids
  /// The tasks of `split` ("seen", "similar", "unseen" or "all") of splits[split_index],
  /// optionally restricted to `only` (ids). Throws SimError on an unknown split or index.
  std::vector<SelectedTask> select(const std::string& split, int split_index = 0,
                                   const std::vector<std::string>& only = {}) const;
};

}  // namespace cavla
