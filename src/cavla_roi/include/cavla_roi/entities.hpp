#pragma once
/// @file entities.hpp
/// Entity extraction: which objects and locations of the scene an instruction is about, with the
/// words they came from. The first step of task-aware ROI (TA-ROI): their masks, with the
/// gripper's, become the ROI mask.
///
/// @code
///   const cavla::Lexicon lexicon = cavla::Lexicon::load("configs/lexicon.yaml");
///   const cavla::EntityExtractor extractor(lexicon);
///   const cavla::Entities e = extractor.extract(task.language, cavla::Vocabulary::from_task(task));
///   // e.objects[0].instance == "ketchup_1", e.locations[0].instance == "basket_1"
/// @endcode

#include <Eigen/Core>
#include <cavla_common/errors.hpp>
#include <cavla_common/task.hpp>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace cavla {

/// Bad input to the ROI package (configs, sizes, cameras).
class RoiError : public InvalidArgument {
 public:
  using InvalidArgument::InvalidArgument;
};

/// Phrases that name a type, beyond the type's own name ("soup" for alphabet_soup,
/// "yellow and white mug" for white_yellow_mug). From configs/lexicon.yaml.
struct Lexicon {
  std::map<std::string, std::vector<std::string>> synonyms;  ///< type -> lower-case phrases
  /// Loads and validates a lexicon (every key checked). Throws ConfigError.
  static Lexicon load(const std::string& path);
};

/// What the scene has that an instruction may name.
struct Vocabulary {
  struct Entry {
    std::string instance;  ///< e.g. "ketchup_1"
    std::string type;      ///< e.g. "ketchup"
    std::string kind;      ///< "object", "fixture" or "region"
    /// Where it is in the base frame (m), when known: resolves "left", "back", ... among
    /// several instances of one type.
    std::optional<Eigen::Vector2d> p_B;
  };
  std::vector<Entry> entries;

  /// The task's objects and fixtures, placed at the centre of their initial region when the
  /// init section puts them On one.
  static Vocabulary from_task(const TaskSpec& task);
  /// Plain names (`--vocabulary a,b,c`): each is an instance and a type.
  static Vocabulary from_names(const std::vector<std::string>& names);
};

/// Characters [begin, end) of the instruction.
struct Span {
  std::size_t begin = 0, end = 0;
  std::string text;
};

struct Entity {
  std::string instance;  ///< the scene's instance; for a noun-phrase fallback, the phrase joined by '_'
  std::string type;      ///< the instance's type, or "phrase" for the fallback
  Span span;
  std::optional<std::string> modifier;  ///< "left", "right", "back" or "front" when one chose the instance
};

struct Entities {
  std::vector<Entity> objects;        ///< what is manipulated, in order of mention
  std::vector<Entity> locations;      ///< where it goes ("in the basket", "on the plate", "in the orange area")
  std::vector<std::string> warnings;  ///< e.g. the instruction names nothing in the scene
  bool empty() const { return objects.empty() && locations.empty(); }
  /// {"objects": [{name (the instance), type, text, span: [begin, end], modifier?}], "locations": [...],
  ///  "warnings": [...]}
  nlohmann::json to_json() const;
};

class EntityExtractor {
 public:
  explicit EntityExtractor(Lexicon lexicon = {});
  /// Longest phrase first, so "soup container" wins over "soup"; the role comes from the words
  /// before a phrase (after "in", "into", "on", "onto", "to", "inside" it is a location). With an
  /// empty vocabulary, noun phrases after "the", "a" or "an" are the entities.
  Entities extract(const std::string& instruction, const Vocabulary& vocabulary) const;
  const Lexicon& lexicon() const { return lexicon_; }

 private:
  Lexicon lexicon_;
};

}  // namespace cavla
