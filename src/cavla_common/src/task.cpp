#include "cavla_common/task.hpp"

#include <cerrno>
#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>

#include "cavla_common/errors.hpp"

namespace cavla {
namespace {

/// An S-expression: an atom or a list, with the position where it starts.
struct SExpr {
  bool is_list = false;
  std::string atom;
  std::vector<SExpr> items;
  int line = 1;
  int column = 1;
};

class Reader {
 public:
  Reader(const std::string& text, const std::string& source) : text_(text), source_(source) {}

  SExpr read_document() {
    skip_space();
    if (at_end()) fail(line_, column_, "empty document: expected '(define ...)'");
    SExpr doc = read_expr();
    skip_space();
    if (!at_end()) fail(line_, column_, "unexpected text after the closing ')' of define");
    return doc;
  }

  [[noreturn]] void fail(int line, int column, const std::string& what) const {
    throw ParseError(source_, line, column, what);
  }

 private:
  bool at_end() const { return pos_ >= text_.size(); }

  void advance() {
    if (text_[pos_] == '\n') {
      ++line_;
      column_ = 1;
    } else {
      ++column_;
    }
    ++pos_;
  }

  void skip_space() {
    while (!at_end()) {
      const char c = text_[pos_];
      if (c == ';') {  // comment to end of line
        while (!at_end() && text_[pos_] != '\n') advance();
      } else if (std::isspace(static_cast<unsigned char>(c))) {
        advance();
      } else {
        break;
      }
    }
  }

  SExpr read_expr() {
    SExpr e;
    e.line = line_;
    e.column = column_;
    const char c = text_[pos_];
    if (c == ')') fail(line_, column_, "unbalanced ')': no '(' is open here");
    if (c == '(') {
      e.is_list = true;
      advance();
      for (;;) {
        skip_space();
        if (at_end()) fail(e.line, e.column, "unbalanced '(': this list is never closed");
        if (text_[pos_] == ')') {
          advance();
          return e;
        }
        e.items.push_back(read_expr());
      }
    }
    while (!at_end()) {
      const char d = text_[pos_];
      if (d == '(' || d == ')' || d == ';' || std::isspace(static_cast<unsigned char>(d))) break;
      e.atom.push_back(d);
      advance();
    }
    return e;
  }

  const std::string& text_;
  const std::string& source_;
  size_t pos_ = 0;
  int line_ = 1;
  int column_ = 1;
};

/// Interprets the S-expression tree as a LIBERO problem.
class Interpreter {
 public:
  explicit Interpreter(const Reader& reader) : reader_(reader) {}

  TaskSpec interpret(const SExpr& doc, const std::string& source) {
    TaskSpec task;
    task.source = source;
    task.goal.kind = Condition::Kind::kAnd;
    if (!doc.is_list || doc.items.empty() || atom_of(doc.items[0]) != "define") {
      fail(doc, "expected '(define (problem NAME) ...)'");
    }
    std::set<std::string> seen;
    for (size_t i = 1; i < doc.items.size(); ++i) {
      const SExpr& section = doc.items[i];
      if (!section.is_list || section.items.empty() || section.items[0].is_list) {
        fail(section, "expected a section such as '(:objects ...)'");
      }
      const std::string& head = section.items[0].atom;
      if (!seen.insert(head).second) fail(section, "section '" + head + "' appears twice");
      if (head == "problem") {
        expect_size(section, 2, "(problem NAME)");
        task.problem_name = atom_of(section.items[1]);
      } else if (head == ":domain") {
        expect_size(section, 2, "(:domain NAME)");
        task.domain = atom_of(section.items[1]);
      } else if (head == ":requirements") {
        for (size_t k = 1; k < section.items.size(); ++k) task.requirements.push_back(atom_of(section.items[k]));
      } else if (head == ":language") {
        task.language = words(section);
      } else if (head == ":regions") {
        for (size_t k = 1; k < section.items.size(); ++k) task.regions.push_back(region(section.items[k]));
      } else if (head == ":fixtures") {
        task.fixtures = typed_list(section);
      } else if (head == ":objects") {
        task.objects = typed_list(section);
      } else if (head == ":obj_of_interest") {
        for (size_t k = 1; k < section.items.size(); ++k) task.obj_of_interest.push_back(atom_of(section.items[k]));
      } else if (head == ":scene_properties") {
        scene_properties(section, task.scene_properties);
      } else if (head == ":init") {
        for (size_t k = 1; k < section.items.size(); ++k) task.init.push_back(condition(section.items[k]));
      } else if (head == ":goal") {
        expect_size(section, 2, "(:goal (And ...))");
        Condition goal = condition(section.items[1]);
        if (goal.kind == Condition::Kind::kAnd) {
          task.goal = std::move(goal);
        } else {
          task.goal.children.push_back(std::move(goal));  // LIBERO wraps a bare goal in And
        }
      } else {
        fail(section.items[0], "unknown section '" + head +
                                   "' (known: problem, :domain, :requirements, :language, :regions, :fixtures, "
                                   ":objects, :obj_of_interest, :scene_properties, :init, :goal)");
      }
    }
    if (!seen.count("problem")) fail(doc, "missing section '(problem NAME)'");
    check_names(task, doc);
    return task;
  }

 private:
  [[noreturn]] void fail(const SExpr& at, const std::string& what) const { reader_.fail(at.line, at.column, what); }

  const std::string& atom_of(const SExpr& e) const {
    if (e.is_list) fail(e, "expected a name, found a list");
    return e.atom;
  }

  void expect_size(const SExpr& e, size_t n, const std::string& form) const {
    if (e.items.size() != n) fail(e, "expected " + form);
  }

  double number(const SExpr& e) const {
    const std::string& s = atom_of(e);
    errno = 0;
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (s.empty() || end != s.c_str() + s.size() || errno == ERANGE) {
      fail(e, "expected a number, found '" + s + "'");
    }
    return v;
  }

  std::string words(const SExpr& section) const {
    std::string out;
    for (size_t k = 1; k < section.items.size(); ++k) {
      if (!out.empty()) out += ' ';
      out += atom_of(section.items[k]);
    }
    return out;
  }

  /// `a b - type c - type2`: names before a dash take the type after it.
  std::vector<Instance> typed_list(const SExpr& section) const {
    std::vector<Instance> out;
    std::vector<std::string> pending;
    for (size_t k = 1; k < section.items.size(); ++k) {
      const std::string& a = atom_of(section.items[k]);
      if (a == "-") {
        if (k + 1 >= section.items.size()) fail(section.items[k], "expected a type after '-'");
        if (pending.empty()) fail(section.items[k], "'-' with no names before it");
        const std::string& type = atom_of(section.items[++k]);
        for (auto& name : pending) out.push_back({name, type});
        pending.clear();
      } else {
        pending.push_back(a);
      }
    }
    // As in LIBERO, names without a type get the generic one.
    const std::string generic = section.items[0].atom == ":objects" ? "object" : "fixture";
    for (auto& name : pending) out.push_back({name, generic});
    return out;
  }

  template <size_t N>
  std::array<double, N> numbers(const SExpr& list, const std::string& what) const {
    if (!list.is_list || list.items.size() != N) {
      fail(list, what + ": expected a list of " + std::to_string(N) + " numbers");
    }
    std::array<double, N> out{};
    for (size_t i = 0; i < N; ++i) out[i] = number(list.items[i]);
    return out;
  }

  Region region(const SExpr& e) const {
    if (!e.is_list || e.items.empty()) fail(e, "expected a region '(NAME (:target T) ...)'");
    Region r;
    r.local_name = atom_of(e.items[0]);
    for (size_t k = 1; k < e.items.size(); ++k) {
      const SExpr& attr = e.items[k];
      if (!attr.is_list || attr.items.empty()) fail(attr, "expected a region attribute such as '(:target T)'");
      const std::string& key = atom_of(attr.items[0]);
      if (key == ":target") {
        expect_size(attr, 2, "(:target NAME)");
        r.target = atom_of(attr.items[1]);
      } else if (key == ":ranges") {
        expect_size(attr, 2, "(:ranges ((x_min y_min x_max y_max) ...))");
        if (!attr.items[1].is_list) fail(attr.items[1], "expected a list of ranges");
        for (const SExpr& range : attr.items[1].items) r.ranges.push_back(numbers<4>(range, "range"));
      } else if (key == ":yaw_rotation") {
        // LIBERO writes (:yaw_rotation ((min max))); the last pair wins, as in LIBERO.
        expect_size(attr, 2, "(:yaw_rotation ((min max)))");
        if (!attr.items[1].is_list) fail(attr.items[1], "expected a list of (min max) pairs");
        for (const SExpr& pair : attr.items[1].items) r.yaw_rotation_rad = numbers<2>(pair, "yaw_rotation");
      } else if (key == ":rgba") {
        expect_size(attr, 2, "(:rgba (r g b a))");
        r.rgba = numbers<4>(attr.items[1], "rgba");
      } else {
        fail(attr.items[0], "unknown region attribute '" + key + "' (known: :target, :ranges, :yaw_rotation, :rgba)");
      }
    }
    if (r.target.empty()) fail(e, "region '" + r.local_name + "' has no (:target NAME)");
    r.name = r.target + "_" + r.local_name;
    return r;
  }

  void scene_properties(const SExpr& section, std::map<std::string, std::string>& out) const {
    for (size_t k = 1; k < section.items.size(); ++k) {
      const SExpr& group = section.items[k];
      if (!group.is_list || group.items.empty()) fail(group, "expected '(NAME (:floor STYLE) ...)'");
      const std::string& name = atom_of(group.items[0]);
      for (size_t j = 1; j < group.items.size(); ++j) {
        const SExpr& attr = group.items[j];
        if (!attr.is_list || attr.items.size() != 2) fail(attr, "expected '(:floor STYLE)' or '(:wall STYLE)'");
        const std::string& key = atom_of(attr.items[0]);
        if (key != ":floor" && key != ":wall")
          fail(attr.items[0], "unknown scene property '" + key + "' (known: :floor, :wall)");
        out[name + "." + key.substr(1)] = atom_of(attr.items[1]);
      }
    }
  }

  Condition condition(const SExpr& e) const {
    if (!e.is_list || e.items.empty()) fail(e, "expected a predicate such as '(On a b)'");
    Condition c;
    const std::string& head = atom_of(e.items[0]);
    std::string lower;
    for (char ch : head) lower.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(ch))));
    if (lower == "and" || lower == "or") {
      c.kind = lower == "and" ? Condition::Kind::kAnd : Condition::Kind::kOr;
      for (size_t k = 1; k < e.items.size(); ++k) c.children.push_back(condition(e.items[k]));
    } else if (lower == "not") {
      if (e.items.size() != 2) fail(e, "'Not' takes exactly one condition");
      c.kind = Condition::Kind::kNot;
      c.children.push_back(condition(e.items[1]));
    } else {
      c.kind = Condition::Kind::kAtom;
      c.predicate = head;
      for (size_t k = 1; k < e.items.size(); ++k) c.arguments.push_back(atom_of(e.items[k]));
      if (c.arguments.empty()) fail(e, "predicate '" + head + "' has no arguments");
    }
    return c;
  }

  void check_names(const TaskSpec& task, const SExpr& doc) const {
    std::set<std::string> names;
    for (const auto& o : task.objects) {
      if (!names.insert(o.name).second) fail(doc, "instance '" + o.name + "' is declared twice");
    }
    for (const auto& f : task.fixtures) {
      if (!names.insert(f.name).second) fail(doc, "instance '" + f.name + "' is declared twice");
    }
    for (const auto& o : task.obj_of_interest) {
      if (!task.find_object(o) && !task.find_fixture(o)) {
        fail(doc, "obj_of_interest '" + o + "' is not a declared object or fixture");
      }
    }
  }

  const Reader& reader_;
};

void append_condition(const Condition& c, std::string& out) {
  out += '(';
  switch (c.kind) {
    case Condition::Kind::kAtom:
      out += c.predicate;
      for (const auto& a : c.arguments) out += ' ' + a;
      break;
    case Condition::Kind::kAnd:
    case Condition::Kind::kOr:
    case Condition::Kind::kNot:
      out += c.kind == Condition::Kind::kAnd ? "And" : c.kind == Condition::Kind::kOr ? "Or" : "Not";
      for (const auto& child : c.children) {
        out += ' ';
        append_condition(child, out);
      }
      break;
  }
  out += ')';
}

void collect_atoms(const Condition& c, std::vector<const Condition*>& out) {
  if (c.kind == Condition::Kind::kAtom) out.push_back(&c);
  for (const auto& child : c.children) collect_atoms(child, out);
}

template <typename T>
const T* find_named(const std::vector<T>& items, const std::string& name) {
  for (const auto& item : items) {
    if (item.name == name) return &item;
  }
  return nullptr;
}

}  // namespace

std::string Condition::to_string() const {
  std::string out;
  append_condition(*this, out);
  return out;
}

std::vector<const Condition*> Condition::atoms() const {
  std::vector<const Condition*> out;
  collect_atoms(*this, out);
  return out;
}

const Region* TaskSpec::find_region(const std::string& full_name) const { return find_named(regions, full_name); }
const Instance* TaskSpec::find_object(const std::string& name) const { return find_named(objects, name); }
const Instance* TaskSpec::find_fixture(const std::string& name) const { return find_named(fixtures, name); }

TaskSpec parse_bddl(const std::string& text, const std::string& source) {
  Reader reader(text, source);
  const SExpr doc = reader.read_document();
  return Interpreter(reader).interpret(doc, source);
}

TaskSpec load_bddl(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot read BDDL file '" + path + "'");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_bddl(text.str(), path);
}

}  // namespace cavla
