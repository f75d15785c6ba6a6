// The key table of the configuration (include/wtp/config/keys.hpp) against what it
// declares: every row bound to a field of its type; the structs' defaults and
// the loader's defaults are the table's; the loader enforces every row's range
// (values just outside fail with the range stated by the table, the bounds
// pass); config/keys.md's key reference is the one written from the table;
// config/cell.yaml (and config/f_production.yaml, its copy) state each key's
// type, range and default as the table does, and hold every key of the table.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include "wtp/config/keys.hpp"
#include "wtp/config/config.hpp"
#include "wtp/yaml/yaml.hpp"

using namespace wtp;
using namespace wtp::keys;

namespace {

std::string repo_file(const std::string& rel) {
  std::ifstream f(rel);
  if (f) return rel;
  const std::string here = __FILE__;
  return here.substr(0, here.rfind("tests/unit/")) + rel;
}

std::string read_text(const std::string& rel) {
  std::ifstream f(repo_file(rel), std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::vector<std::string> split_lines(const std::string& t) {
  std::vector<std::string> v;
  std::istringstream in(t);
  std::string l;
  while (std::getline(in, l)) v.push_back(l);
  return v;
}

// The object a row's accessor reads: Config, or a list item.
const void* root_in(const Key& k, const Config& c, const WallConfig& w, const GuidanceModeConfig& m) {
  return k.access.root == Root::wall ? static_cast<const void*>(&w)
         : k.access.root == Root::mode ? static_cast<const void*>(&m)
                                       : static_cast<const void*>(&c);
}

// What the table says a row's value is when left out, for the object `root`
// of configuration `c` (a default written as another key reads that key).
Value table_default(const Key& k, const Config& c) {
  if (k.def_key.empty()) return canonical(k, k.dflt);
  Value v;
  find_key(k.def_key)->access.get(&c, v);
  return v;
}

Value field_value(const Key& k, const void* root) {
  Value v;
  k.access.get(root, v);
  return canonical(k, v);
}

std::string show(const Value& v) {
  std::ostringstream o;
  o << "{i " << v.i << ", x [";
  for (double d : v.x) o << d << " ";
  o << "], s '" << v.s << "'}";
  return o.str();
}

bool item_row(const Key& k) { return k.path.find("[]") != std::string::npos; }

// ---------------------------------------------------------- cell.yaml lines

// One key line of a configuration file: `key: value  # comment`, or a key
// commented out (`# key: value  # comment`), with its dotted path.
struct KeyLine {
  std::string path;
  int line = 0;  // 1-based
  int indent = 0;
  bool commented = false;
  std::string comment;  // after the `#`, trimmed
};

std::string trim(const std::string& s) {
  const std::size_t a = s.find_first_not_of(' ');
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(' ') - a + 1);
}

// Block-style key lines only: list items (`- ...`) and comment lines are not
// keys; their nesting is by indentation, as in config/cell.yaml.
std::vector<KeyLine> key_lines(const std::vector<std::string>& lines) {
  static const std::regex key_re("^([a-z_][a-z0-9_]*):(?: (.*))?$");
  static const std::regex commented_re("^# ([a-z_][a-z0-9_]*): \\S.*?\\s+# (.*)$");
  std::vector<KeyLine> out;
  std::vector<std::pair<int, std::string>> stack;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string& l = lines[i];
    const std::size_t ind = l.find_first_not_of(' ');
    if (ind == std::string::npos) continue;
    const std::string rest = l.substr(ind);
    std::smatch m;
    KeyLine k;
    k.line = int(i) + 1;
    k.indent = int(ind);
    std::string key;
    if (rest[0] == '#') {
      if (!std::regex_match(rest, m, commented_re)) continue;
      key = m[1];
      k.commented = true;
      k.comment = trim(m[2]);
    } else if (rest[0] == '-' || !std::regex_match(rest, m, key_re)) {
      continue;
    } else {
      key = m[1];
      const std::size_t h = rest.find('#');
      if (h != std::string::npos) k.comment = trim(rest.substr(h + 1));
    }
    while (!stack.empty() && stack.back().first >= int(ind)) stack.pop_back();
    for (const auto& s : stack) k.path += s.second + ".";
    k.path += key;
    if (!k.commented) stack.emplace_back(int(ind), key);
    out.push_back(k);
  }
  return out;
}

const KeyLine* line_of(const std::vector<KeyLine>& ls, const std::string& path) {
  for (const KeyLine& k : ls)
    if (k.path == path) return &k;
  return nullptr;
}

// The item keys documented above a list (`#   name   string (required): ...`):
// the comment block right above the list's line or above the line of the
// section that holds it.
std::map<std::string, std::string> item_docs(const std::vector<std::string>& lines, const std::vector<KeyLine>& ls,
                                             const std::string& list) {
  std::map<std::string, std::string> docs;
  const KeyLine* kl = line_of(ls, list);
  if (!kl) return docs;
  int j = kl->line - 2;  // 0-based index of the line above
  while (j >= 0) {
    const KeyLine* above = nullptr;
    for (const KeyLine& k : ls)
      if (k.line == j + 1 && !k.commented && list.compare(0, k.path.size() + 1, k.path + ".") == 0) above = &k;
    if (!above) break;
    --j;
  }
  static const std::regex doc_re("^#\\s+([a-z_]+)\\s{2,}(\\S.*)$");
  for (; j >= 0 && !lines[size_t(j)].empty() && lines[size_t(j)][0] == '#'; --j) {
    std::smatch m;
    if (std::regex_match(lines[size_t(j)], m, doc_re)) docs[m[1]] = m[2];
  }
  return docs;
}

// Removes the line of `path` and every following line indented deeper.
std::vector<std::string> without(const std::vector<std::string>& lines, const KeyLine& k) {
  std::vector<std::string> out(lines.begin(), lines.begin() + (k.line - 1));
  std::size_t i = size_t(k.line);
  for (; i < lines.size(); ++i) {
    const std::size_t ind = lines[i].find_first_not_of(' ');
    if (ind != std::string::npos && int(ind) <= k.indent) break;
  }
  out.insert(out.end(), lines.begin() + long(i), lines.end());
  return out;
}

std::string joined(const std::vector<std::string>& lines) {
  std::string s;
  for (const std::string& l : lines) s += l + "\n";
  return s;
}

bool starts_with_head(const std::string& comment, const std::string& head) {
  return comment == head || comment.compare(0, head.size() + 1, head + ":") == 0;
}

// A number as the messages write it, formatted here (shortest of %.6g..%.17g that reads back).
std::string num(double v) {
  char b[40];
  for (int p = 6; p <= 17; ++p) {
    std::snprintf(b, sizeof b, "%.*g", p, v);
    if (std::strtod(b, nullptr) == v) break;
  }
  return b;
}

// The loader's message for a number outside `r`, written here from the row's bounds.
std::string range_message(const Range& r) {
  if (r.lo_set && r.hi_set)
    return "must be in " + std::string(r.lo_incl ? "[" : "(") + num(r.lo) + ", " + num(r.hi) + (r.hi_incl ? "]" : ")");
  if (r.lo_set) return std::string("must be ") + (r.lo_incl ? ">= " : "> ") + num(r.lo);
  return std::string("must be ") + (r.hi_incl ? "<= " : "< ") + num(r.hi);
}

// config/cell.yaml with the value of `path` replaced by `value`; `shown` gets
// the path the loader reports (walls[0].x for an item key). False when the
// key has no line (or item) to edit.
bool with_value(const std::string& path, const std::string& value, std::string& text, std::string& shown) {
  std::vector<std::string> lines = split_lines(read_text("config/cell.yaml"));
  const std::vector<KeyLine> ls = key_lines(lines);
  const std::size_t br = path.find("[]");
  if (br == std::string::npos) {
    const KeyLine* k = line_of(ls, path);
    if (!k || k->commented) return false;
    const std::string leaf = path.substr(path.rfind('.') == std::string::npos ? 0 : path.rfind('.') + 1);
    lines[size_t(k->line - 1)] = std::string(size_t(k->indent), ' ') + leaf + ": " + value;
    shown = path;
    text = joined(lines);
    return true;
  }
  const std::string list = path.substr(0, br), leaf = path.substr(br + 3);
  const KeyLine* k = line_of(ls, list);
  if (!k) return false;
  const std::regex item_key("([{,] *)" + leaf + ": (\\[[^\\]]*\\]|[^,}]+)");
  int index = 0;
  for (std::size_t i = size_t(k->line); i < lines.size(); ++i) {
    const std::size_t ind = lines[i].find_first_not_of(' ');
    if (ind == std::string::npos || lines[i][ind] == '#') continue;
    if (int(ind) <= k->indent) break;
    if (lines[i].compare(ind, 2, "- ") != 0) continue;
    if (std::regex_search(lines[i], item_key)) {
      lines[i] = std::regex_replace(lines[i], item_key, "$1" + leaf + ": " + value, std::regex_constants::format_first_only);
      shown = list + "[" + std::to_string(index) + "]." + leaf;
      text = joined(lines);
      return true;
    }
    ++index;
  }
  return false;
}

}  // namespace

// ------------------------------------------------------------------ the table

TEST(KeyTable, PathsAreUniqueAndEveryKeySitsUnderItsSection) {
  const std::vector<Key>& t = key_table();
  ASSERT_GT(t.size(), 100u);
  std::set<std::string> seen;
  for (const Key& k : t) {
    EXPECT_TRUE(seen.insert(k.path).second) << "twice: " << k.path;
    EXPECT_FALSE(k.doc.empty()) << k.path << " has no doc line";
    const std::string parent = k.parent();
    if (parent.empty()) continue;
    // the parent (its list's row for an item key) comes before the key
    const std::string row = parent.size() > 2 && parent.compare(parent.size() - 2, 2, "[]") == 0
                                ? parent.substr(0, parent.size() - 2)
                                : parent;
    const Key* p = find_key(row);
    ASSERT_NE(p, nullptr) << k.path << ": no row for " << row;
    EXPECT_TRUE(p->type == Type::section || p->type == Type::list) << k.path;
    EXPECT_LT(p, &k) << row << " must come before " << k.path;
    EXPECT_EQ(find_key(k.path), &k);
  }
}

TEST(KeyTable, EveryKeyIsBoundToAFieldOfItsType) {
  for (const Key& k : key_table()) {
    if (k.type == Type::section || (k.type == Type::list && find_key(k.path + "[].name"))) {
      // a section's accessor, if any, is its presence flag; a list of items
      // with keys of their own is bound item by item
      if (k.access.set) {
        EXPECT_EQ(k.access.field, Field::boolean) << k.path;
      }
      continue;
    }
    ASSERT_TRUE(k.access.get && k.access.set) << k.path << " is bound to no field";
    const Root want = k.path.compare(0, 8, "walls[].") == 0            ? Root::wall
                      : k.path.compare(0, 17, "guidance.modes[].") == 0 ? Root::mode
                                                                        : Root::config;
    EXPECT_EQ(k.access.root, want) << k.path;
    const Field f = k.access.field;
    switch (k.type) {
      case Type::boolean: EXPECT_EQ(f, Field::boolean) << k.path; break;
      case Type::integer: EXPECT_EQ(f, Field::integer) << k.path; break;
      case Type::number: EXPECT_EQ(f, Field::number) << k.path; break;
      case Type::string:
      case Type::ipv4: EXPECT_EQ(f, Field::text) << k.path; break;
      case Type::choice:
        EXPECT_TRUE(f == Field::enumeration || f == Field::boolean || f == Field::text) << k.path;
        break;
      case Type::vector:
        EXPECT_EQ(f, Field::vector) << k.path;
        EXPECT_EQ(k.access.len, k.len) << k.path;
        break;
      case Type::pose: EXPECT_EQ(f, Field::pose) << k.path; break;
      default: EXPECT_NE(f, Field::none) << k.path; break;
    }
  }
}

// A value written through a row's accessor is read back from the field, and
// no other row's field changes (each row has a field of its own).
TEST(KeyTable, EachRowWritesItsOwnField) {
  for (const Key& k : key_table()) {
    if (!k.access.set || k.type == Type::section) continue;
    Config c;
    WallConfig w;
    GuidanceModeConfig m;
    void* root = const_cast<void*>(root_in(k, c, w, m));
    Value v;
    k.access.get(root, v);
    v.i = v.i == 0 ? 1 : 0;
    for (double& x : v.x) x += 0.5;
    v.s += "x";
    if (k.type == Type::choice) v.s = k.names.back() == canonical(k, v).s ? k.names.front() : k.names.back();
    if (k.path == "sensor.bias") v = Value{0, {1, 2, 3, 4, 5, 6}, ""};
    if (k.path == "tool.monitored_points") v = Value{0, {1, 2, 3}, ""};
    const Config before_c = c;
    k.access.set(root, canonical(k, v));
    Value back;
    k.access.get(root, back);
    for (const Key& o : key_table()) {
      if (&o == &k || !o.access.get || o.type == Type::section || o.access.root != k.access.root) continue;
      Config oc = before_c;
      WallConfig ow;
      GuidanceModeConfig om;
      EXPECT_EQ(field_value(o, root_in(o, c, w, m)), field_value(o, root_in(o, oc, ow, om)))
          << "writing " << k.path << " changed " << o.path;
    }
    const Value want = canonical(k, v);
    switch (k.type) {
      case Type::boolean:
      case Type::integer: EXPECT_EQ(back.i, want.i) << k.path; break;
      case Type::choice: EXPECT_EQ(canonical(k, back).s, want.s) << k.path; break;
      case Type::string:
      case Type::ipv4: EXPECT_EQ(back.s, want.s) << k.path; break;
      case Type::custom:
        if (k.path == "sensor.bias") {
          EXPECT_EQ(back.x, want.x) << k.path;
        }
        break;
      default: EXPECT_EQ(back.x, want.x) << k.path; break;
    }
  }
}

// The defaults of the structs in include/wtp/config/config.hpp (and of
// control::StabilitySpec) are the table's.
TEST(KeyTable, StructDefaultsAreTheTableDefaults) {
  const Config c;
  const WallConfig w;
  const GuidanceModeConfig m;
  int checked = 0;
  for (const Key& k : key_table()) {
    if (k.need != Need::defaulted) continue;
    EXPECT_EQ(field_value(k, root_in(k, c, w, m)), table_default(k, c))
        << k.path << ": struct " << show(field_value(k, root_in(k, c, w, m))) << ", table "
        << show(table_default(k, c));
    ++checked;
  }
  EXPECT_GT(checked, 60);
}

// config/cell.yaml without every key that is not required loads, and then
// every key holds the table's default (a mode's keys: the single default mode).
TEST(KeyTable, LeftOutKeysTakeTheTableDefaults) {
  std::vector<std::string> lines = split_lines(read_text("config/cell.yaml"));
  int removed = 0;
  for (const Key& k : key_table()) {
    if (k.need == Need::required || item_row(k)) continue;
    const std::vector<KeyLine> ls = key_lines(lines);
    const KeyLine* kl = line_of(ls, k.path);
    if (!kl || kl->commented) continue;  // inside a section removed already, or commented out
    lines = without(lines, *kl);
    ++removed;
  }
  EXPECT_GT(removed, 30);
  const std::string text = joined(lines);
  Config c;
  Diagnostics d;
  ASSERT_TRUE(load_config_string(text, "minimal.yaml", c, d)) << d.str() << text;
  ASSERT_EQ(c.guidance.modes.size(), 1u);
  const WallConfig none;
  int checked = 0;
  for (const Key& k : key_table()) {
    if (k.need != Need::defaulted) continue;
    EXPECT_EQ(field_value(k, root_in(k, c, none, c.guidance.modes[0])), table_default(k, c))
        << k.path << ": loaded " << show(field_value(k, root_in(k, c, none, c.guidance.modes[0]))) << ", table "
        << show(table_default(k, c));
    ++checked;
  }
  EXPECT_GT(checked, 60);
  // and the optional sections are absent, with what their absence means
  EXPECT_FALSE(c.virtual_tool.variable_damping.enabled);
  EXPECT_FALSE(c.virtual_tool.speed_limit.enabled);
  EXPECT_TRUE(c.walls.empty());
  EXPECT_TRUE(c.c4g.sim_path.empty());
}

// Every range of the table is the loader's: a value just outside fails at its
// key with the range stated by the row, a closed bound loads.
TEST(KeyTable, TheLoaderEnforcesEveryRangeOfTheTable) {
  int outside = 0, bounds = 0;
  for (const Key& k : key_table()) {
    const bool ints = k.type == Type::integer, reals = k.type == Type::number || k.type == Type::vector;
    if (!ints && !reals) continue;
    struct Case {
      std::string value, message;
      bool valid;
    };
    std::vector<Case> cases;
    auto wrap = [&](const std::string& v) {
      if (k.type != Type::vector) return v;
      std::string s = "[";
      for (int i = 0; i < k.len; ++i) s += (i ? ", " : "") + v;
      return s + "]";
    };
    if (ints) {
      const bool lo = k.ilo != INT64_MIN, hi = k.ihi != INT64_MAX;
      const std::string msg = lo && hi ? "must be in [" + std::to_string(k.ilo) + ", " + std::to_string(k.ihi) + "]"
                                       : "must be >= " + std::to_string(k.ilo);
      if (lo) cases.push_back({std::to_string(k.ilo - 1), msg, false});
      if (hi) cases.push_back({std::to_string(k.ihi + 1), msg, false});
      if (lo) cases.push_back({std::to_string(k.ilo), msg, true});
      if (hi) cases.push_back({std::to_string(k.ihi), msg, true});
    } else {
      const Range& r = k.range;
      if (!r.lo_set && !r.hi_set) continue;
      const std::string msg = range_message(r);
      if (r.lo_set) cases.push_back({wrap(num(r.lo_incl ? r.lo - 1.0 : r.lo)), msg, false});
      if (r.hi_set) cases.push_back({wrap(num(r.hi_incl ? r.hi * 1.5 + 1.0 : r.hi)), msg, false});
      if (r.lo_set && r.lo_incl) cases.push_back({wrap(num(r.lo)), msg, true});
      if (r.hi_set && r.hi_incl) cases.push_back({wrap(num(r.hi)), msg, true});
    }
    for (const Case& cs : cases) {
      std::string text, shown;
      if (!with_value(k.path, cs.value, text, shown)) break;  // a key with no line of its own (a pose's parts)
      if (k.type == Type::vector) shown += "[0]";
      Config c;
      Diagnostics d;
      load_config_string(text, "range.yaml", c, d);
      const Diagnostic* e = d.find(shown);
      if (cs.valid) {
        // the bound itself passes the range (a rule across keys may still refuse it)
        EXPECT_TRUE(e == nullptr || e->what != cs.message) << k.path << " = " << cs.value << ": " << d.str();
        ++bounds;
      } else {
        ASSERT_NE(e, nullptr) << k.path << " = " << cs.value << " was accepted:\n" << d.str();
        EXPECT_EQ(e->what, cs.message) << k.path << " = " << cs.value;
        ++outside;
      }
    }
  }
  std::printf("[ keys ] %d values outside a range refused, %d bounds accepted\n", outside, bounds);
  EXPECT_GT(outside, 120);
  EXPECT_GT(bounds, 90);
}

TEST(KeyTable, RulesAreCheckedAtKeysOfTheTable) {
  static const std::regex quoted("`([a-z_][a-z0-9_.\\[\\]]*)`");
  for (const Rule& r : rule_table()) {
    EXPECT_FALSE(r.text.empty());
    EXPECT_NE(r.check, nullptr);
    for (const std::string& at : r.at)
      EXPECT_TRUE(find_key(at) != nullptr || at == "walls[]") << r.text << ": checked at " << at;
    // a key the rule's text names with its full path is a key of the table
    for (std::sregex_iterator it(r.text.begin(), r.text.end(), quoted), end; it != end; ++it) {
      const std::string p = (*it)[1];
      if (p.find('.') != std::string::npos || p.find("[]") != std::string::npos) {
        EXPECT_NE(find_key(p), nullptr) << r.text << ": names " << p;
      }
    }
  }
}

// ------------------------------------------------------------------ keys.md

TEST(KeysMd, TheKeyReferenceIsTheOneWrittenFromTheTable) {
  const std::string md = read_text("config/keys.md");
  const std::size_t b = md.find(kBeginMark);
  ASSERT_NE(b, std::string::npos) << "config/keys.md lacks " << kBeginMark;
  const std::size_t e = md.find(kEndMark, b);
  ASSERT_NE(e, std::string::npos) << "config/keys.md lacks " << kEndMark;
  std::ostringstream ref;
  write_reference(ref);
  EXPECT_EQ(md.substr(b, e + std::string(kEndMark).size() + 1 - b), ref.str())
      << "config/keys.md is stale: run build/wtp_keys config/keys.md";
  // every key is in it, each with its default or need
  for (const Key& k : key_table()) {
    const bool heading = k.parent().empty() && k.type == Type::section;
    EXPECT_NE(ref.str().find(heading ? "### `" + k.path + "`" : "| `" + k.path + "` |"), std::string::npos) << k.path;
  }
}

// ---------------------------------------------------------------- cell.yaml

// Each key line's comment starts with the row's type, range, unit and
// (default) / (required) / (optional); an item key's line above its list too.
TEST(CellYaml, EveryCommentStatesTheTablesTypeRangeAndDefault) {
  for (const char* file : {"config/cell.yaml", "config/f_production.yaml"}) {
    const std::vector<std::string> lines = split_lines(read_text(file));
    const std::vector<KeyLine> ls = key_lines(lines);
    ASSERT_GT(ls.size(), 100u) << file;
    for (const KeyLine& l : ls) {
      const Key* k = find_key(l.path);
      ASSERT_NE(k, nullptr) << file << ":" << l.line << ": " << l.path << " is no key of the table";
      EXPECT_TRUE(starts_with_head(l.comment, comment_head(*k)))
          << file << ":" << l.line << ": " << l.path << ": the comment should start with \"" << comment_head(*k)
          << "\", it is \"" << l.comment << "\"";
      if (l.commented) {
        EXPECT_NE(k->need, Need::required) << file << ":" << l.line << ": required, commented out";
      }
    }
    for (const char* list : {"walls", "guidance.modes"}) {
      const std::map<std::string, std::string> docs = item_docs(lines, ls, list);
      for (const Key& k : key_table()) {
        if (k.parent() != std::string(list) + "[]") continue;
        const auto it = docs.find(k.leaf());
        ASSERT_NE(it, docs.end()) << file << ": " << k.path << " is not described above " << list;
        EXPECT_TRUE(starts_with_head(it->second, comment_head(k)))
            << file << ": " << k.path << ": should start with \"" << comment_head(k) << "\", it is \"" << it->second
            << "\"";
      }
    }
  }
}

// Every key of the table is written in config/cell.yaml (a list item's keys in
// one item at least), or commented out when it may be left out.
TEST(CellYaml, HoldsEveryKeyOfTheTable) {
  const std::string text = read_text("config/cell.yaml");
  const std::vector<KeyLine> ls = key_lines(split_lines(text));
  Node root;
  Diagnostics d;
  ASSERT_TRUE(parse_yaml_string(text, "cell.yaml", root, d)) << d.str();
  // the keys of every item of the two lists, as written
  std::set<std::string> item_keys;
  for (const std::pair<const char*, const char*>& list :
       {std::make_pair("walls", ""), std::make_pair("guidance", "modes")}) {
    const Node* n = root.find(list.first);
    if (n && *list.second) n = n->find(list.second);
    ASSERT_TRUE(n && n->is_sequence()) << list.first;
    const std::string prefix = std::string(list.first) + (*list.second ? std::string(".") + list.second : "") + "[].";
    for (const Node& item : n->items)
      for (const std::string& key : item.keys) item_keys.insert(prefix + key);
  }
  // ... and of a mode shown commented out ("  # - {...}" in guidance.modes), which must load once
  // uncommented, like a commented-out key.
  bool in_guidance = false;
  std::string enabled;
  for (const std::string& line : split_lines(text)) {
    if (!line.empty() && line[0] != ' ' && line[0] != '#') in_guidance = line.rfind("guidance:", 0) == 0;
    const std::size_t h = line.find("# - {");
    const bool item = in_guidance && h != std::string::npos && line.find_first_not_of(' ') == h;
    enabled += (item ? line.substr(0, h) + "  " + line.substr(h + 2) : line) + "\n";
    if (!item) continue;
    Node shown;
    Diagnostics di;
    ASSERT_TRUE(parse_yaml_string(line.substr(h + 2), "cell.yaml", shown, di)) << di.str() << line;
    ASSERT_TRUE(shown.is_sequence() && shown.items.size() == 1u) << line;
    for (const std::string& key : shown.items[0].keys) item_keys.insert("guidance.modes[]." + key);
  }
  Config with_shown;
  Diagnostics dl;
  EXPECT_TRUE(load_config_string(enabled, "cell.yaml", with_shown, dl)) << dl.str();
  EXPECT_GT(with_shown.guidance.modes.size(), 5u);  // the shown mode is one more
  for (const Key& k : key_table()) {
    if (item_row(k)) {
      EXPECT_EQ(item_keys.count(k.path), 1u) << k.path << " is in no item of config/cell.yaml";
      continue;
    }
    const KeyLine* l = line_of(ls, k.path);
    EXPECT_NE(l, nullptr) << k.path << " is not in config/cell.yaml (write it, or comment it out when optional)";
  }
  // and c4g.sim, optional and absent, is commented out
  const KeyLine* sim = line_of(ls, "c4g.sim");
  ASSERT_NE(sim, nullptr);
  EXPECT_TRUE(sim->commented);
}

// ------------------------------------------------------------ fuzz dictionary

// tests/fuzz/config.dict gives the fuzzer every key (as `key:`) and every
// choice name of the table.
TEST(FuzzDictionary, HoldsEveryKeyAndNameOfTheTable) {
  const std::string dict = read_text("tests/fuzz/config.dict");
  ASSERT_FALSE(dict.empty());
  std::set<std::string> entries;
  for (const std::string& l : split_lines(dict))
    if (l.size() > 2 && l.front() == '"' && l.back() == '"') entries.insert(l.substr(1, l.size() - 2));
  for (const Key& k : key_table()) {
    const std::string leaf = k.leaf();
    EXPECT_EQ(entries.count(leaf + ":"), 1u) << "tests/fuzz/config.dict lacks \"" << leaf << ":\" (" << k.path << ")";
    for (const std::string& n : k.names) EXPECT_EQ(entries.count(n), 1u) << "tests/fuzz/config.dict lacks \"" << n << "\"";
  }
}
