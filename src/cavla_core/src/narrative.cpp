#include "cavla_core/narrative.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cavla_common/config.hpp>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace cavla {

namespace {

std::string lower_words(const std::string& s) {
  std::string out;
  bool space = true;
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    if (std::isalnum(c) || c == '\'' || c == '-') {
      out.push_back(static_cast<char>(std::tolower(c)));
      space = false;
    } else if (c == ',' || c == ';') {
      if (!out.empty() && out.back() == ' ') out.pop_back();
      out += " , ";
      space = true;
    } else if (!space) {
      out.push_back(' ');
      space = true;
    }
  }
  while (!out.empty() && out.back() == ' ') out.pop_back();
  return out;
}

std::vector<std::string> words_of(const std::string& s) {
  std::vector<std::string> w;
  std::istringstream in(s);
  for (std::string x; in >> x;) w.push_back(x);
  return w;
}

std::string join(const std::vector<std::string>& w, std::size_t b, std::size_t e, const char* sep = " ") {
  std::string out;
  for (std::size_t i = b; i < e && i < w.size(); ++i) out += (out.empty() ? "" : sep) + w[i];
  return out;
}

bool is_article(const std::string& w) { return w == "the" || w == "a" || w == "an" || w == "both" || w == "all"; }

/// "the X" for a phrase, without a doubled article.
std::string the(const std::string& phrase) {
  auto w = words_of(phrase);
  while (!w.empty() && is_article(w.front())) w.erase(w.begin());
  return w.empty() ? std::string("the target") : "the " + join(w, 0, w.size());
}

const std::vector<std::string>& verbs() {
  static const std::vector<std::string> v{"pick", "place", "put",  "move", "bring",  "set",  "grab",  "take", "lift",
                                          "open", "close", "shut", "turn", "switch", "push", "stack", "drop", "carry"};
  return v;
}
bool is_verb(const std::string& w) { return std::find(verbs().begin(), verbs().end(), w) != verbs().end(); }

/// The prepositions that introduce a location, longest first.
const std::vector<std::vector<std::string>>& location_preps() {
  static const std::vector<std::vector<std::string>> p{{"on", "top", "of"},
                                                       {"in", "front", "of"},
                                                       {"into"},
                                                       {"onto"},
                                                       {"inside"},
                                                       {"in"},
                                                       {"on"},
                                                       {"to"},
                                                       {"at"},
                                                       {"over"},
                                                       {"next", "to"},
                                                       {"toward"},
                                                       {"towards"}};
  return p;
}

/// Where a location preposition starts at word i, and how many words it has (0 when none).
std::size_t prep_at(const std::vector<std::string>& w, std::size_t i) {
  for (const auto& p : location_preps()) {
    if (i + p.size() <= w.size() && std::equal(p.begin(), p.end(), w.begin() + static_cast<long>(i))) {
      return p.size();
    }
  }
  return 0;
}

/// The clauses of an instruction: split at "then", ",", ";" and at "and" before a verb.
std::vector<std::vector<std::string>> clauses_of(const std::vector<std::string>& w) {
  std::vector<std::vector<std::string>> out(1);
  for (std::size_t i = 0; i < w.size(); ++i) {
    const bool then = w[i] == "then";
    const bool comma = w[i] == ",";
    const bool and_verb =
        w[i] == "and" && i + 1 < w.size() && (is_verb(w[i + 1]) || (w[i + 1] == "then") || (w[i + 1] == "finally"));
    if (then || comma || and_verb) {
      if (!out.back().empty()) out.emplace_back();
      continue;
    }
    if (w[i] == "finally" || w[i] == "first" || w[i] == "please" || w[i] == "now") continue;
    out.back().push_back(w[i]);
  }
  while (!out.empty() && out.back().empty()) out.pop_back();
  return out;
}

/// The known phrase of `phrases` that occurs in `text` (longest first), or empty.
std::string known_phrase(const std::string& text, std::vector<std::string> phrases) {
  std::sort(phrases.begin(), phrases.end(), [](const auto& a, const auto& b) { return a.size() > b.size(); });
  const std::string padded = " " + text + " ";
  for (const std::string& p : phrases) {
    if (!p.empty() && padded.find(" " + lower_words(p) + " ") != std::string::npos) return lower_words(p);
  }
  return {};
}

/// Objects of a phrase "X and Y" (and "both X and Y").
std::vector<std::string> split_objects(const std::string& phrase, const NarrativeContext& ctx) {
  std::vector<std::string> out;
  const auto w = words_of(phrase);
  std::vector<std::string> cur;
  for (const auto& x : w) {
    if (x == "and") {
      if (!cur.empty()) out.push_back(join(cur, 0, cur.size()));
      cur.clear();
    } else {
      cur.push_back(x);
    }
  }
  if (!cur.empty()) out.push_back(join(cur, 0, cur.size()));
  if (!ctx.objects.empty()) {
    for (std::string& o : out) {
      const std::string k = known_phrase(o, ctx.objects);
      if (!k.empty()) o = k;
    }
  }
  return out;
}

struct Motion {
  std::string verb;                  // the clause's verb (with "on"/"off"/"up" for turn and pick)
  std::vector<std::string> objects;  // what it acts on
  std::string location;              // where it goes, or empty
  std::string preposition;           // "in", "on", ... of the location
};

Motion parse_clause(const std::vector<std::string>& c, const std::vector<std::string>& last_objects,
                    const NarrativeContext& ctx) {
  Motion m;
  std::size_t i = 0;
  while (i < c.size() && !is_verb(c[i])) ++i;
  if (i == c.size()) return m;
  m.verb = c[i++];
  // Particles: "pick up", "turn on", "switch off", "put down".
  if (i < c.size() && (c[i] == "up" || c[i] == "on" || c[i] == "off" || c[i] == "down") &&
      (m.verb == "pick" || m.verb == "turn" || m.verb == "switch" || m.verb == "put")) {
    if (m.verb == "turn" || m.verb == "switch") m.verb += " " + c[i];
    ++i;
  }
  std::size_t j = i;
  std::size_t prep = 0;
  while (j < c.size() && (prep = prep_at(c, j)) == 0) ++j;
  // "turn on the stove": "on" after the verb was its particle, not a location.
  std::string object_text = join(c, i, j);
  if (prep > 0) {
    m.preposition = join(c, j, j + prep);
    m.location = join(c, j + prep, c.size());
    if (!ctx.locations.empty()) {
      const std::string k = known_phrase(m.location, ctx.locations);
      if (!k.empty()) m.location = k;
    }
  }
  const auto ow = words_of(object_text);
  if (ow.empty() || (ow.size() == 1 && (ow[0] == "it" || ow[0] == "them" || ow[0] == "both"))) {
    m.objects = last_objects;
  } else {
    m.objects = split_objects(object_text, ctx);
  }
  return m;
}

void pick_place_steps(std::vector<std::string>& steps, const std::string& object, const std::string& location,
                      const std::string& preposition) {
  steps.push_back("locate " + the(object));
  steps.push_back("grasp " + the(object));
  steps.push_back("lift " + the(object));
  if (location.empty()) return;
  const bool into = preposition == "in" || preposition == "into" || preposition == "inside";
  steps.push_back("move over " + the(location));
  steps.push_back("lower " + the(object) + (into ? " into " : " onto ") + the(location));
  steps.push_back("release " + the(object));
}

}  // namespace

std::string Narrative::text() const {
  std::string out;
  for (const std::string& s : steps) out += (out.empty() ? "" : " -> ") + s;
  return out;
}

std::vector<Narrative> Narrative::subtasks() const {
  std::vector<Narrative> out;
  bool located = false;  // the current part has its "locate" step
  for (const std::string& step : steps) {
    const bool locate = step.rfind("locate ", 0) == 0;
    if (out.empty() || (locate && located)) out.push_back(Narrative{instruction, {}, source, {}});
    located = located || locate;
    out.back().steps.push_back(step);
  }
  if (out.size() <= 1) return {*this};
  return out;
}

Narrative Decomposer::narrate(const std::string& instruction, const NarrativeContext& context) {
  Narrative n;
  n.instruction = instruction;
  n.source = name();
  const auto words = words_of(lower_words(instruction));
  std::vector<std::string> last;
  std::vector<Motion> motions;
  for (const auto& c : clauses_of(words)) {
    Motion m = parse_clause(c, last, context);
    if (m.verb.empty()) continue;
    // "pick up the X" followed by "place it in Y" is one pick-and-place.
    if (!motions.empty() && motions.back().location.empty() &&
        (motions.back().verb == "pick" || motions.back().verb == "grab" || motions.back().verb == "take" ||
         motions.back().verb == "lift") &&
        (m.verb == "place" || m.verb == "put" || m.verb == "set" || m.verb == "drop" || m.verb == "move") &&
        m.objects == motions.back().objects) {
      motions.back().location = m.location;
      motions.back().preposition = m.preposition;
      motions.back().verb = "place";
      continue;
    }
    if (!m.objects.empty()) last = m.objects;
    motions.push_back(std::move(m));
  }
  for (const Motion& m : motions) {
    const std::string& v = m.verb;
    for (const std::string& object : m.objects.empty() ? std::vector<std::string>{"target"} : m.objects) {
      if (v == "open" || v == "close" || v == "shut") {
        n.steps.push_back("locate " + the(object));
        if (v == "open") {
          n.steps.push_back("grasp the handle of " + the(object));
          n.steps.push_back("pull " + the(object) + " open");
          n.steps.push_back("release the handle");
        } else {
          n.steps.push_back("move to the front of " + the(object));
          n.steps.push_back("push " + the(object) + " closed");
          n.steps.push_back("retreat");
        }
      } else if (v.rfind("turn", 0) == 0 || v.rfind("switch", 0) == 0) {
        const bool off = v.size() > 4 && v.substr(v.size() - 3) == "off";
        n.steps.push_back("locate " + the(object));
        n.steps.push_back("move over the switch of " + the(object));
        n.steps.push_back(std::string("press the switch to turn it ") + (off ? "off" : "on"));
        n.steps.push_back("retreat");
      } else if (v == "push") {
        n.steps.push_back("locate " + the(object));
        n.steps.push_back("move behind " + the(object));
        n.steps.push_back("push " + the(object) + (m.location.empty() ? "" : " toward " + the(m.location)));
        n.steps.push_back("retreat");
      } else {
        pick_place_steps(n.steps, object, m.location, m.preposition);
      }
    }
  }
  if (n.steps.empty()) {
    // Never raise on an unseen task: a generic narrative that still names what was said.
    n.steps = {"locate the objects of the task", "approach them", "do as instructed: " + lower_words(instruction),
               "retreat"};
    n.warnings.push_back("the decomposer found no known action in '" + instruction + "': a generic narrative");
  }
  return n;
}

// --- Cache ----------------------------------------------------------------------------------

std::string normalized_instruction(const std::string& instruction) {
  std::string out;
  for (const auto& w : words_of(lower_words(instruction))) {
    if (w != ",") out += (out.empty() ? "" : " ") + w;
  }
  return out;
}

std::vector<Narrative> CacheNarrator::entries() const {
  std::vector<Narrative> out;
  for (const auto& [instruction, steps] : table_) out.push_back(Narrative{instruction, steps, "cache", {}});
  return out;
}

CacheNarrator::CacheNarrator(const std::string& path, std::unique_ptr<NarrativeProvider> fallback)
    : fallback_(fallback ? std::move(fallback) : std::make_unique<Decomposer>()) {
  const ConfigNode root = ConfigNode::load_file(path);
  for (const ConfigNode& n : root.child("narratives").elements()) {
    const auto steps = n.get<std::vector<std::string>>("steps");
    if (steps.empty()) n.fail("steps", "is empty");
    table_[normalized_instruction(n.get<std::string>("instruction"))] = steps;
  }
  root.finish();
}

Narrative CacheNarrator::narrate(const std::string& instruction, const NarrativeContext& context) {
  const auto it = table_.find(normalized_instruction(instruction));
  if (it == table_.end()) {
    Narrative n = fallback_->narrate(instruction, context);
    n.warnings.insert(n.warnings.begin(), "'" + instruction + "' is not in the narrative cache: the " +
                                              std::string(fallback_->name()) + " answered");
    return n;
  }
  Narrative n;
  n.instruction = instruction;
  n.steps = it->second;
  n.source = name();
  return n;
}

void CacheNarrator::write(const std::string& path, const std::vector<Narrative>& narratives) {
  YAML::Emitter out;
  out << YAML::BeginMap << YAML::Key << "narratives" << YAML::Value << YAML::BeginSeq;
  for (const Narrative& n : narratives) {
    out << YAML::Flow << YAML::BeginMap << YAML::Key << "instruction" << YAML::Value << n.instruction << YAML::Key
        << "steps" << YAML::Value << YAML::Flow << n.steps << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  const std::filesystem::path p(path);
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
  std::ofstream f(path);
  f << "# Narrative cache: instruction -> steps (cavla_core CacheNarrator).\n" << out.c_str() << "\n";
  if (!f) throw CoreError("cannot write the narrative cache '" + path + "'");
}

// --- Prompt ---------------------------------------------------------------------------------

ChatPrompt narrative_prompt(const std::string& instruction, const NarrativeContext& context) {
  ChatPrompt p;
  p.system =
      "You plan motions for a robot arm with a two-finger parallel gripper working on a table. "
      "Rewrite the user's task as a short sequence of steps the arm can carry out one after "
      "another, the way a careful person would: find the object, grip it where it is easy to hold, "
      "lift it clear, carry it above the place it belongs, set it down gently and let go.";
  std::ostringstream u;
  u << "Examples.\n"
    << "Task: pick up the ketchup and place it in the basket\n"
    << "Steps: locate the ketchup -> grasp the ketchup -> lift the ketchup -> move over the basket -> "
       "lower the ketchup into the basket -> release the ketchup\n"
    << "Task: open the top drawer of the cabinet\n"
    << "Steps: locate the top drawer -> grasp the handle of the top drawer -> pull the top drawer open -> "
       "release the handle\n"
    << "Task: place both the milk and the butter on the plate\n"
    << "Steps: locate the milk -> grasp the milk -> lift the milk -> move over the plate -> lower the milk "
       "onto the plate -> release the milk -> locate the butter -> grasp the butter -> lift the butter -> "
       "move over the plate -> lower the butter onto the plate -> release the butter\n\n"
    << "Rules: name only objects that are in the scene";
  if (!context.objects.empty() || !context.locations.empty()) {
    u << " (";
    std::string all;
    for (const auto* list : {&context.objects, &context.locations}) {
      for (const auto& x : *list) all += (all.empty() ? "" : ", ") + x;
    }
    u << all << ")";
  }
  u << ", and use only actions a parallel gripper can do: locate, grasp, lift, move over, lower, "
       "release, push, pull, press. Answer with the steps on one line, separated by \"->\", and "
       "nothing else.\n\n"
    << "Task: " << lower_words(instruction) << "\nSteps:";
  p.user = u.str();
  return p;
}

std::vector<std::string> parse_steps(const std::string& answer) {
  std::string text = answer;
  // Only the first paragraph after an optional "Steps:" counts.
  const auto at = lower_words(text).find("steps");
  if (at == 0) text = text.substr(text.find(':') == std::string::npos ? 5 : text.find(':') + 1);
  std::vector<std::string> out;
  std::string cur;
  auto flush = [&] {
    std::string s = cur;
    cur.clear();
    // Numbering ("1.", "2)") and bullets ("-", "*").
    std::size_t b = s.find_first_not_of(" \t*-");
    if (b == std::string::npos) return;
    s = s.substr(b);
    std::size_t k = 0;
    while (k < s.size() && std::isdigit(static_cast<unsigned char>(s[k]))) ++k;
    if (k > 0 && k < s.size() && (s[k] == '.' || s[k] == ')' || s[k] == ':')) s = s.substr(k + 1);
    while (!s.empty() && (std::isspace(static_cast<unsigned char>(s.back())) || s.back() == '.')) s.pop_back();
    b = s.find_first_not_of(" \t");
    if (b == std::string::npos) return;
    out.push_back(lower_words(s.substr(b)));
  };
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '\n' || (text.compare(i, 2, "->") == 0)) {
      flush();
      if (text[i] != '\n') ++i;
    } else {
      cur.push_back(text[i]);
    }
  }
  flush();
  return out;
}

std::unique_ptr<NarrativeProvider> make_narrator(const ConfigNode& cot, const std::string& base_dir) {
  const std::string provider = cot.get_choice("provider", {"decomposer", "cache", "llm"}, std::string("decomposer"));
  auto resolve = [&](const std::string& p) {
    return std::filesystem::path(p).is_absolute() ? p : (std::filesystem::path(base_dir) / p).string();
  };
  if (provider == "decomposer") return std::make_unique<Decomposer>();
  if (provider == "cache") return std::make_unique<CacheNarrator>(resolve(cot.get<std::string>("path")));
  LlmOptions o;
  o.base_url = cot.get<std::string>("base_url", o.base_url);
  o.model = cot.get<std::string>("model", o.model);
  o.timeout_s = cot.get_in<double>("timeout_s", 0.1, 600.0, o.timeout_s);
  o.retries = cot.get_in<int>("retries", 0, 10, o.retries);
  o.temperature = cot.get_in<double>("temperature", 0.0, 2.0, o.temperature);
  o.max_tokens = cot.get_in<int>("max_tokens", 16, 8192, o.max_tokens);
  if (const auto k = cot.get_optional<std::string>("api_key_env")) o.api_key_env = *k;
  if (const auto c = cot.get_optional<std::string>("cache_path")) o.cache_path = resolve(*c);
  return std::make_unique<LlmNarrator>(o);
}

}  // namespace cavla
