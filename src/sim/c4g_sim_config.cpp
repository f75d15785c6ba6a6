// Strict loader of config/c4g_sim.yaml (libyaml document API). Errors are one line each:
// FILE:LINE:COL: key.path: what is wrong (got X)
#include <yaml.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

#include "wtp/c4g_sim.hpp"
#include "wtp/yaml.hpp"

namespace wtp {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

std::string one_line(const std::string& s) { return escape_one_line(s); }

struct Ctx {
  yaml_document_t* doc;
  const std::string& file;
  std::vector<std::string>& errors;

  void err(const yaml_node_t* n, const std::string& path, const std::string& what, const std::string& got) {
    std::ostringstream o;
    o << file << ":" << (n ? n->start_mark.line + 1 : 1) << ":" << (n ? n->start_mark.column + 1 : 1) << ": " << one_line(path)
      << ": " << what;
    if (!got.empty()) o << " (got " << one_line(got) << ")";
    errors.push_back(o.str());
  }
  yaml_node_t* node(int id) { return yaml_document_get_node(doc, id); }
  static std::string text(const yaml_node_t* n) {
    if (n == nullptr) return "nothing";
    if (n->type == YAML_SCALAR_NODE)
      return std::string(reinterpret_cast<const char*>(n->data.scalar.value), n->data.scalar.length);
    return n->type == YAML_MAPPING_NODE ? "a mapping" : "a list";
  }

  bool number(yaml_node_t* n, const std::string& path, double lo, double hi, double& out) {
    if (n == nullptr || n->type != YAML_SCALAR_NODE) {
      err(n, path, "expected a number", text(n));
      return false;
    }
    const std::string s = text(n);
    char* end = nullptr;
    errno = 0;
    double v = std::strtod(s.c_str(), &end);
    if (s.empty() || end == s.c_str() || *end != '\0' || errno == ERANGE || !std::isfinite(v)) {
      err(n, path, "expected a finite number", s);
      return false;
    }
    if (v < lo || v > hi) {
      std::ostringstream o;
      o << "out of range " << lo << ".." << hi;
      err(n, path, o.str(), s);
      return false;
    }
    out = v;
    return true;
  }
  bool integer(yaml_node_t* n, const std::string& path, long lo, long hi, long& out) {
    if (n == nullptr || n->type != YAML_SCALAR_NODE) {
      err(n, path, "expected an integer", text(n));
      return false;
    }
    const std::string s = text(n);
    char* end = nullptr;
    errno = 0;
    long v = std::strtol(s.c_str(), &end, 0);
    if (s.empty() || end == s.c_str() || *end != '\0' || errno == ERANGE) {
      err(n, path, "expected an integer", s);
      return false;
    }
    if (v < lo || v > hi) {
      err(n, path, "out of range " + std::to_string(lo) + ".." + std::to_string(hi), s);
      return false;
    }
    out = v;
    return true;
  }
  // A list of exactly 6 numbers, each in lo..hi; scale applied to the stored values.
  bool six(yaml_node_t* n, const std::string& path, double lo, double hi, std::array<double, 6>& out,
           double scale = 1.0) {
    if (n == nullptr || n->type != YAML_SEQUENCE_NODE) {
      err(n, path, "expected a list of 6 numbers", text(n));
      return false;
    }
    const long cnt = long(n->data.sequence.items.top - n->data.sequence.items.start);
    if (cnt != 6) {
      err(n, path, "expected exactly 6 numbers", std::to_string(cnt) + " items");
      return false;
    }
    bool ok = true;
    std::array<double, 6> v{};
    for (int i = 0; i < 6; ++i) {
      double x = 0;
      if (!number(node(n->data.sequence.items.start[i]), path + "[" + std::to_string(i) + "]", lo, hi, x)) ok = false;
      v[size_t(i)] = x * scale;
    }
    if (ok) out = v;
    return ok;
  }
  bool boolean(yaml_node_t* n, const std::string& path, bool& out) {
    const std::string s = text(n);
    if (n && n->type == YAML_SCALAR_NODE && (s == "true" || s == "false")) {
      out = s == "true";
      return true;
    }
    err(n, path, "expected true or false", s);
    return false;
  }
};

// Iterates a mapping; f(key, value_node, path) returns false for an unknown key.
template <typename F>
void each_key(Ctx& c, yaml_node_t* map, const std::string& prefix, F f) {
  if (map == nullptr || map->type != YAML_MAPPING_NODE) {
    c.err(map, prefix.empty() ? "(top level)" : prefix, "expected a mapping", Ctx::text(map));
    return;
  }
  std::vector<std::string> seen;
  for (yaml_node_pair_t* p = map->data.mapping.pairs.start; p < map->data.mapping.pairs.top; ++p) {
    yaml_node_t* k = c.node(p->key);
    yaml_node_t* v = c.node(p->value);
    const std::string key = Ctx::text(k);
    const std::string path = prefix.empty() ? key : prefix + "." + key;
    if (k == nullptr || k->type != YAML_SCALAR_NODE) {
      c.err(k, prefix.empty() ? "(top level)" : prefix, "keys must be plain names", key);
      continue;
    }
    bool dup = false;
    for (const auto& s : seen) dup |= s == key;
    if (dup) {
      c.err(k, path, "duplicate key", key);
      continue;
    }
    seen.push_back(key);
    if (!f(key, v, path)) c.err(k, path, "unknown key", key);
  }
}

bool parse_doc(Ctx& c, yaml_node_t* root, C4gSimConfig& cfg) {
  const size_t before = c.errors.size();
  long li = 0;
  double d = 0;
  each_key(c, root, "", [&](const std::string& key, yaml_node_t* v, const std::string& path) {
    if (key == "sample_time_ms") {
      if (c.integer(v, path, 1, 100, li)) cfg.sample_time_ms = int(li);
    } else if (key == "software_version") {
      each_key(c, v, path, [&](const std::string& k2, yaml_node_t* v2, const std::string& p2) {
        if (k2 == "major") { if (c.integer(v2, p2, 0, 1000000, li)) cfg.version_major = int32_t(li); }
        else if (k2 == "minor") { if (c.integer(v2, p2, 0, 1000000, li)) cfg.version_minor = int32_t(li); }
        else if (k2 == "build") { if (c.integer(v2, p2, 0, 1000000, li)) cfg.version_build = int32_t(li); }
        else return false;
        return true;
      });
    } else if (key == "velocity_scale") {
      if (c.number(v, path, 1e-6, 1e6, d)) cfg.velocity_scale = d;
    } else if (key == "drive_on_delay_s") {
      if (c.number(v, path, 0.0, 60.0, d)) cfg.drive_on_delay_s = d;
    } else if (key == "axes_map") {
      std::array<double, 6> a{};
      if (c.six(v, path, 0, 5, a)) {
        bool used[6] = {false, false, false, false, false, false}, ok = true;
        for (int i = 0; i < 6; ++i) {
          const int b = int(a[size_t(i)]);
          if (double(b) != a[size_t(i)] || used[b]) ok = false; else used[b] = true;
        }
        if (!ok) c.err(v, path, "must be a permutation of 0..5", "");
        else for (int i = 0; i < 6; ++i) cfg.axes_map[size_t(i)] = int(a[size_t(i)]);
      }
    } else if (key == "calibration") {
      c.six(v, path, -1e5, 1e5, cfg.calibration);
    } else if (key == "transmission") {
      std::array<double, 6> a{};
      if (c.six(v, path, -1000, 1000, a)) {
        bool ok = true;
        for (int i = 0; i < 6; ++i)
          if (std::fabs(a[size_t(i)]) < 1.0) {
            c.err(v, path + "[" + std::to_string(i) + "]", "|kr| must be at least 1", std::to_string(a[size_t(i)]));
            ok = false;
          }
        if (ok) cfg.transmission = a;
      }
    } else if (key == "coupling") {
      each_key(c, v, path, [&](const std::string& k2, yaml_node_t* v2, const std::string& p2) {
        if (k2 == "k54") { if (c.number(v2, p2, -10, 10, d)) cfg.k54 = d; }
        else if (k2 == "k64") { if (c.number(v2, p2, -10, 10, d)) cfg.k64 = d; }
        else if (k2 == "k65") { if (c.number(v2, p2, -10, 10, d)) cfg.k65 = d; }
        else return false;
        return true;
      });
    } else if (key == "following_error_rad") {
      c.six(v, path, 1e-4, 1.0, cfg.following_error_rad);
    } else if (key == "current_limit_a") {
      c.six(v, path, 0.01, 1000, cfg.current_limit_a);
    } else if (key == "servo") {
      each_key(c, v, path, [&](const std::string& k2, yaml_node_t* v2, const std::string& p2) {
        if (k2 == "bandwidth_hz") { if (c.number(v2, p2, 0.5, 200, d)) cfg.servo_bandwidth_hz = d; }
        else if (k2 == "damping") { if (c.number(v2, p2, 0.1, 5, d)) cfg.servo_damping = d; }
        else return false;
        return true;
      });
    } else if (key == "initial_q_deg") {
      std::array<double, 6> a{};
      if (c.six(v, path, -2700, 2700, a, kDeg)) {
        const double lo[6] = {-170, -85, -170, -210, -130, -2700}, hi[6] = {170, 155, 0, 210, 130, 2700};
        bool ok = true;
        for (int i = 0; i < 6; ++i)
          if (a[size_t(i)] < lo[i] * kDeg - 1e-12 || a[size_t(i)] > hi[i] * kDeg + 1e-12) {
            c.err(v, path + "[" + std::to_string(i) + "]", "outside the joint limits " + std::to_string(int(lo[i])) +
                  ".." + std::to_string(int(hi[i])) + " deg", std::to_string(a[size_t(i)] / kDeg));
            ok = false;
          }
        if (ok) cfg.initial_q_rad = a;
      }
    } else if (key == "max_speed_deg_s") {
      c.six(v, path, 1, 2000, cfg.max_speed_rad_s, kDeg);
    } else if (key == "max_accel_rad_s2") {
      c.six(v, path, 0.1, 1000, cfg.max_accel_rad_s2);
    } else if (key == "faults") {
      each_key(c, v, path, [&](const std::string& k2, yaml_node_t* v2, const std::string& p2) {
        if (k2 == "drop_at") { if (c.integer(v2, p2, -1, 1000000000L, li)) cfg.faults.drop_at = li; }
        else if (k2 == "drop_count") { if (c.integer(v2, p2, 0, 1000000, li)) cfg.faults.drop_count = int(li); }
        else if (k2 == "delay_at") { if (c.integer(v2, p2, -1, 1000000000L, li)) cfg.faults.delay_at = li; }
        else if (k2 == "delay_ms") { if (c.number(v2, p2, 0, 1000, d)) cfg.faults.delay_ms = d; }
        else if (k2 == "stop_at") { if (c.integer(v2, p2, -1, 1000000000L, li)) cfg.faults.stop_at = li; }
        else if (k2 == "drive_off_at_s") { if (c.number(v2, p2, -1, 1e6, d)) cfg.faults.drive_off_at_s = d; }
        else return false;
        return true;
      });
    } else {
      return false;
    }
    return true;
  });
  return c.errors.size() == before;
}

}  // namespace

bool parse_c4g_sim_config(const std::string& text, const std::string& name, C4gSimConfig& out,
                          std::vector<std::string>& errors) {
  yaml_parser_t parser;
  yaml_document_t doc;
  if (!yaml_parser_initialize(&parser)) {
    errors.push_back(name + ":1:1: (file): cannot initialise the YAML parser");
    return false;
  }
  yaml_parser_set_input_string(&parser, reinterpret_cast<const unsigned char*>(text.data()), text.size());
  if (!yaml_parser_load(&parser, &doc)) {
    std::ostringstream o;
    o << name << ":" << parser.problem_mark.line + 1 << ":" << parser.problem_mark.column + 1
      << ": (file): YAML syntax error: " << (parser.problem ? parser.problem : "unknown");
    errors.push_back(o.str());
    yaml_parser_delete(&parser);
    return false;
  }
  C4gSimConfig cfg;
  bool ok = true;
  yaml_node_t* root = yaml_document_get_root_node(&doc);
  if (root == nullptr) {
    errors.push_back(name + ":1:1: (file): empty document");
    ok = false;
  } else {
    Ctx c{&doc, name, errors};
    ok = parse_doc(c, root, cfg);
  }
  yaml_document_delete(&doc);
  yaml_parser_delete(&parser);
  if (ok) out = cfg;
  return ok;
}

bool load_c4g_sim_config(const std::string& path, C4gSimConfig& out, std::vector<std::string>& errors) {
  std::ifstream f(path, std::ios::binary);
  if (!f) {
    errors.push_back(path + ":1:1: (file): cannot open: " + std::strerror(errno));
    return false;
  }
  std::ostringstream ss;
  ss << f.rdbuf();
  return parse_c4g_sim_config(ss.str(), path, out, errors);
}

}  // namespace wtp
