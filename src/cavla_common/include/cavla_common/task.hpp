#pragma once
/// @file task.hpp
/// TaskSpec: a task parsed from a BDDL file (LIBERO's task language).
///
/// The parser accepts all of LIBERO's problem syntax: `problem`, `:domain`, `:requirements`,
/// `:language`, `:regions` (with `:target`, `:ranges`, `:yaw_rotation`, `:rgba`), `:fixtures`,
/// `:objects`, `:obj_of_interest`, `:scene_properties`, `:init` and `:goal` with nested
/// And / Or / Not. Anything else is a ParseError with line and column. Which object types and
/// predicates a simulator supports is that simulator's concern, not the parser's.

#include <array>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace cavla {

/// A placement region. Its full name is `<target>_<local name>`, as LIBERO names it, and is
/// what predicates refer to (e.g. `floor_bin_region`, `basket_1_contain_region`).
struct Region {
  std::string name;        ///< full name, e.g. "floor_bin_region"
  std::string local_name;  ///< as written, e.g. "bin_region"
  std::string target;      ///< fixture or object it belongs to, e.g. "floor"
  /// Axis-aligned rectangles [x_min, y_min, x_max, y_max] in the target's frame, m.
  std::vector<std::array<double, 4>> ranges;
  std::optional<std::array<double, 2>> yaw_rotation_rad;  ///< [min, max] yaw, rad
  std::optional<std::array<double, 4>> rgba;              ///< colour for visualisation
};

/// A named instance of a type, from `:objects` or `:fixtures` (`ketchup_1 - ketchup`).
struct Instance {
  std::string name;
  std::string type;
};

/// A condition tree of init and goal sections. Atoms are predicates applied to names.
struct Condition {
  enum class Kind { kAtom, kAnd, kOr, kNot };
  Kind kind = Kind::kAtom;
  std::string predicate;               ///< for atoms, as written (e.g. "On", "In", "Open")
  std::vector<std::string> arguments;  ///< for atoms
  std::vector<Condition> children;     ///< for And / Or (any number) and Not (exactly one)

  /// S-expression form, e.g. "(And (In ketchup_1 basket_1_contain_region))".
  std::string to_string() const;
  /// All atoms of the tree in order.
  std::vector<const Condition*> atoms() const;
};

/// A parsed BDDL problem.
struct TaskSpec {
  std::string source;        ///< file name or "<string>"
  std::string problem_name;  ///< e.g. "LIBERO_Floor_Manipulation"
  std::string domain;        ///< e.g. "robosuite"
  std::string language;      ///< the instruction, words joined by single spaces
  std::vector<std::string> requirements;
  std::vector<Region> regions;
  std::vector<Instance> fixtures;
  std::vector<Instance> objects;
  std::vector<std::string> obj_of_interest;
  std::map<std::string, std::string> scene_properties;  ///< e.g. floor -> style
  std::vector<Condition> init;                          ///< one entry per top-level init predicate
  Condition goal;                                       ///< always an And at the top

  const Region* find_region(const std::string& full_name) const;
  const Instance* find_object(const std::string& name) const;
  const Instance* find_fixture(const std::string& name) const;
};

/// Parses BDDL text. `source` names the origin in error messages.
/// Throws ParseError (file:line:column) on malformed input or an unknown section.
TaskSpec parse_bddl(const std::string& text, const std::string& source = "<string>");

/// Reads and parses a BDDL file. Throws Error when the file cannot be read.
TaskSpec load_bddl(const std::string& path);

}  // namespace cavla
