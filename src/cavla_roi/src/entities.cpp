#include "cavla_roi/entities.hpp"

#include <algorithm>
#include <cavla_common/config.hpp>
#include <cctype>
#include <set>

namespace cavla {
namespace {

struct Token {
  std::string word;  // lower case
  std::size_t begin, end;
};

std::vector<Token> tokenize(const std::string& text) {
  std::vector<Token> out;
  std::size_t i = 0;
  while (i < text.size()) {
    if (!std::isalnum(static_cast<unsigned char>(text[i]))) {
      ++i;
      continue;
    }
    const std::size_t b = i;
    std::string w;
    while (i < text.size() && std::isalnum(static_cast<unsigned char>(text[i]))) {
      w += static_cast<char>(std::tolower(static_cast<unsigned char>(text[i])));
      ++i;
    }
    out.push_back({w, b, i});
  }
  return out;
}

std::vector<std::string> words_of(const std::string& phrase) {
  std::vector<std::string> out;
  for (const Token& t : tokenize(phrase)) out.push_back(t.word);
  return out;
}

std::string spaced(std::string name) {
  std::replace(name.begin(), name.end(), '_', ' ');
  return name;
}

/// "ketchup_1" -> "ketchup".
std::string without_index(const std::string& instance) {
  const auto us = instance.find_last_of('_');
  if (us == std::string::npos || us + 1 == instance.size()) return instance;
  const bool digits = std::all_of(instance.begin() + static_cast<long>(us) + 1, instance.end(),
                                  [](char c) { return std::isdigit(static_cast<unsigned char>(c)) != 0; });
  return digits ? instance.substr(0, us) : instance;
}

const std::set<std::string> kLocative = {"in", "into", "on", "onto", "to", "inside", "at", "over", "toward", "towards"};
const std::set<std::string> kSkipBeforePhrase = {"the", "a", "an", "its", "top", "of"};
const std::set<std::string> kDeterminers = {"the", "a", "an"};
const std::set<std::string> kPhraseStops = {
    "and",   "then", "in",   "into", "on",   "onto", "to",   "of",   "at",    "it",   "with",  "from", "inside", "both",
    "place", "put",  "pick", "up",   "over", "near", "next", "that", "which", "left", "right", "back", "front"};

std::optional<std::string> modifier_word(const std::string& w) {
  if (w == "left" || w == "right" || w == "back" || w == "front") return w;
  if (w == "rear" || w == "far") return std::string("back");
  if (w == "near") return std::string("front");
  return std::nullopt;
}

struct Phrase {
  std::vector<std::string> words;
  std::size_t entry;
  bool exact_type;  // the type's own name, not a synonym
};

}  // namespace

Lexicon Lexicon::load(const std::string& path) {
  const ConfigNode root = ConfigNode::load_file(path);
  Lexicon l;
  const ConfigNode types = root.child("types");
  for (const std::string& type : types.keys()) {
    std::vector<std::string> phrases;
    for (const std::string& p : types.get<std::vector<std::string>>(type)) {
      const auto w = words_of(p);
      if (w.empty()) types.fail(type, "a synonym has no words");
      std::string joined;
      for (const auto& x : w) joined += (joined.empty() ? "" : " ") + x;
      phrases.push_back(joined);
    }
    l.synonyms[type] = phrases;
  }
  types.finish();
  root.finish();
  return l;
}

Vocabulary Vocabulary::from_task(const TaskSpec& task) {
  Vocabulary v;
  std::map<std::string, Eigen::Vector2d> placed;
  for (const Condition& c : task.init) {
    if (c.kind != Condition::Kind::kAtom || c.predicate != "On" || c.arguments.size() != 2) continue;
    const Region* r = task.find_region(c.arguments[1]);
    if (!r || r->ranges.empty()) continue;
    Eigen::Vector2d centre = Eigen::Vector2d::Zero();
    for (const auto& box : r->ranges) centre += Eigen::Vector2d(0.5 * (box[0] + box[2]), 0.5 * (box[1] + box[3]));
    placed[c.arguments[0]] = centre / static_cast<double>(r->ranges.size());
  }
  auto add = [&](const Instance& i, const char* kind) {
    Entry e{i.name, i.type, kind, std::nullopt};
    if (auto it = placed.find(i.name); it != placed.end()) e.p_B = it->second;
    v.entries.push_back(e);
  };
  for (const Instance& i : task.objects) add(i, "object");
  for (const Instance& i : task.fixtures) add(i, "fixture");
  return v;
}

Vocabulary Vocabulary::from_names(const std::vector<std::string>& names) {
  Vocabulary v;
  for (const std::string& n : names) {
    if (n.empty()) continue;
    v.entries.push_back({n, without_index(n), "object", std::nullopt});
  }
  return v;
}

nlohmann::json Entities::to_json() const {
  auto list = [](const std::vector<Entity>& es) {
    nlohmann::json a = nlohmann::json::array();
    for (const Entity& e : es) {
      nlohmann::json j = {
          {"name", e.instance}, {"type", e.type}, {"text", e.span.text}, {"span", {e.span.begin, e.span.end}}};
      if (e.modifier) j["modifier"] = *e.modifier;
      a.push_back(j);
    }
    return a;
  };
  return {{"objects", list(objects)}, {"locations", list(locations)}, {"warnings", warnings}};
}

EntityExtractor::EntityExtractor(Lexicon lexicon) : lexicon_(std::move(lexicon)) {}

Entities EntityExtractor::extract(const std::string& instruction, const Vocabulary& vocabulary) const {
  const std::vector<Token> tokens = tokenize(instruction);
  Entities out;
  auto role_is_location = [&](std::size_t first) {
    for (std::size_t k = first; k-- > 0;) {
      if (kSkipBeforePhrase.count(tokens[k].word) || modifier_word(tokens[k].word)) continue;
      return kLocative.count(tokens[k].word) > 0;
    }
    return false;
  };
  auto span_of = [&](std::size_t a, std::size_t b) {  // tokens [a, b)
    return Span{tokens[a].begin, tokens[b - 1].end,
                instruction.substr(tokens[a].begin, tokens[b - 1].end - tokens[a].begin)};
  };

  if (vocabulary.entries.empty()) {  // noun phrases after a determiner
    for (std::size_t i = 0; i < tokens.size(); ++i) {
      if (!kDeterminers.count(tokens[i].word)) continue;
      std::size_t j = i + 1;
      while (j < tokens.size() && !kPhraseStops.count(tokens[j].word) && !kDeterminers.count(tokens[j].word)) ++j;
      if (j == i + 1) continue;
      std::string name;
      for (std::size_t k = i + 1; k < j; ++k) name += (name.empty() ? "" : "_") + tokens[k].word;
      Entity e{name, "phrase", span_of(i + 1, j), std::nullopt};
      (role_is_location(i) ? out.locations : out.objects).push_back(e);
      i = j - 1;
    }
    if (out.empty()) out.warnings.push_back("no noun phrase found in \"" + instruction + "\"");
    return out;
  }

  // Every phrase that names an entry.
  std::vector<Phrase> phrases;
  for (std::size_t e = 0; e < vocabulary.entries.size(); ++e) {
    const auto& entry = vocabulary.entries[e];
    std::set<std::string> seen;
    auto add = [&](const std::string& p, bool exact) {
      if (seen.insert(p).second && !words_of(p).empty()) phrases.push_back({words_of(p), e, exact});
    };
    add(spaced(entry.type), true);
    add(spaced(without_index(entry.instance)), true);
    if (auto it = lexicon_.synonyms.find(entry.type); it != lexicon_.synonyms.end()) {
      for (const auto& p : it->second) add(p, false);
    }
  }
  auto matches_at = [&](const Phrase& p, std::size_t i) {
    if (i + p.words.size() > tokens.size()) return false;
    for (std::size_t k = 0; k < p.words.size(); ++k) {
      const std::string& w = tokens[i + k].word;
      const bool last = k + 1 == p.words.size();
      if (w != p.words[k] && !(last && (w == p.words[k] + "s" || w == p.words[k] + "es"))) return false;  // plurals
    }
    return true;
  };

  std::set<std::pair<std::string, bool>> taken;  // (instance, is location)
  for (std::size_t i = 0; i < tokens.size();) {
    std::size_t best_len = 0;
    std::vector<const Phrase*> best;
    for (const Phrase& p : phrases) {
      if (!matches_at(p, i)) continue;
      if (p.words.size() > best_len) {
        best_len = p.words.size();
        best.clear();
      }
      if (p.words.size() == best_len) best.push_back(&p);
    }
    if (best.empty()) {
      ++i;
      continue;
    }
    // Candidates: the matched entries; a type's own name beats a synonym of another type.
    const bool any_exact = std::any_of(best.begin(), best.end(), [](const Phrase* p) { return p->exact_type; });
    std::vector<std::size_t> entries;
    for (const Phrase* p : best) {
      if ((!any_exact || p->exact_type) && std::find(entries.begin(), entries.end(), p->entry) == entries.end()) {
        entries.push_back(p->entry);
      }
    }
    std::set<std::string> types;
    for (std::size_t e : entries) types.insert(vocabulary.entries[e].type);
    const Span span = span_of(i, i + best_len);
    if (types.size() > 1) {
      std::string list;
      for (const auto& t : types) list += (list.empty() ? "" : ", ") + t;
      out.warnings.push_back("\"" + span.text + "\" could be any of " + list + "; took " +
                             vocabulary.entries[entries.front()].type);
      const std::string first_type = vocabulary.entries[entries.front()].type;
      entries.erase(std::remove_if(entries.begin(), entries.end(),
                                   [&](std::size_t e) { return vocabulary.entries[e].type != first_type; }),
                    entries.end());
    }
    // Several instances of one type: a spatial modifier near the phrase picks one.
    std::size_t chosen = entries.front();
    std::optional<std::string> modifier;
    if (entries.size() > 1) {
      for (std::size_t k = (i >= 2 ? i - 2 : 0); k < std::min(tokens.size(), i + best_len + 4); ++k) {
        if (k >= i && k < i + best_len) continue;
        if ((modifier = modifier_word(tokens[k].word))) break;
      }
      const bool placed = std::all_of(entries.begin(), entries.end(),
                                      [&](std::size_t e) { return vocabulary.entries[e].p_B.has_value(); });
      if (modifier && placed) {
        // Base frame: x forward (away from the robot), y left.
        auto score = [&](std::size_t e) {
          const Eigen::Vector2d& p = *vocabulary.entries[e].p_B;
          if (*modifier == "left") return p.y();
          if (*modifier == "right") return -p.y();
          if (*modifier == "back") return p.x();
          return -p.x();  // front
        };
        chosen = *std::max_element(entries.begin(), entries.end(),
                                   [&](std::size_t a, std::size_t b) { return score(a) < score(b); });
      } else {
        out.warnings.push_back("\"" + span.text + "\" matches " + std::to_string(entries.size()) + " instances" +
                               (modifier ? " without positions" : " and no left/right/back/front says which") +
                               "; took " + vocabulary.entries[chosen].instance);
        modifier.reset();
      }
    }
    const auto& entry = vocabulary.entries[chosen];
    const bool location = role_is_location(i);
    if (taken.insert({entry.instance, location}).second) {
      (location ? out.locations : out.objects).push_back({entry.instance, entry.type, span, modifier});
    }
    i += best_len;
  }
  if (out.empty()) {
    out.warnings.push_back("the instruction \"" + instruction +
                           "\" names nothing in the scene: the ROI is the whole image");
  }
  return out;
}

}  // namespace cavla
