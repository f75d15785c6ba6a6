// Scenario loader (CONTRACT section 3) and the pure evaluation helpers.
#include "wtp/scenario.hpp"

#include <cstring>

namespace wtp {

const char* to_string(FaultKind k) {
  static const char* const n[] = {"c4g_drop",          "c4g_late",        "sensor_stuck",   "sensor_saturate",
                                  "sensor_disconnect", "pendant_silence", "pendant_bad_crc", "slot_overrun"};
  unsigned i = static_cast<unsigned>(k);
  return i < static_cast<unsigned>(kFaultKindCount) ? n[i] : "?";
}

bool parse_fault_kind(const std::string& s, FaultKind& out) {
  for (int i = 0; i < kFaultKindCount; ++i)
    if (s == to_string(static_cast<FaultKind>(i))) {
      out = static_cast<FaultKind>(i);
      return true;
    }
  return false;
}

namespace {

const std::vector<std::string>& enable_names() {  // released | center | panic (not `unknown`)
  static const std::vector<std::string> v = [] {
    std::vector<std::string> r;
    for (Enable e : {Enable::released, Enable::center, Enable::panic}) r.emplace_back(to_string(e));
    return r;
  }();
  return v;
}
const std::vector<std::string>& button_names() {
  static const std::vector<std::string> v = [] {
    std::vector<std::string> r;
    for (int i = 0; i < kButtonCount; ++i) r.emplace_back(to_string(static_cast<Button>(i)));
    return r;
  }();
  return v;
}
const std::vector<std::string>& kind_names() {
  static const std::vector<std::string> v = [] {
    std::vector<std::string> r;
    for (int i = 0; i < kFaultKindCount; ++i) r.emplace_back(to_string(static_cast<FaultKind>(i)));
    return r;
  }();
  return v;
}

bool is_identifier(const std::string& s) {
  if (s.empty()) return false;
  for (char c : s)
    if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_')) return false;
  return true;
}

class ScenarioLoader {
 public:
  explicit ScenarioLoader(Diagnostics& d) : d_(d) {}

  void load(const Node& root, Scenario& s) {
    if (root.is_null()) {
      d_.error(root.mark, "(document)", "empty scenario", "nothing");
      return;
    }
    MapReader r(&root, "", d_);
    if (!r.ok()) return;
    dur_ok_ = r.num("duration", s.duration, Range::open_closed(0.0, 1e6), Req::required) && r.get("duration");
    r.vec<6>("initial_joints", s.initial_joints, Range::closed(-100.0, 100.0), Req::required);
    {
      const Node* n = r.get("noise");
      MapReader nr(n, "noise", d_, r.mark());
      if (nr.ok()) {
        nr.num("force", s.noise.force, Range::closed(0.0, 1000.0));
        nr.num("torque", s.noise.torque, Range::closed(0.0, 1000.0));
        nr.finish();
      }
    }
    if (r.num("drive_on_at", s.drive_on_at, Range::ge(0.0)) && r.get("drive_on_at") && dur_ok_ &&
        s.drive_on_at > s.duration)
      d_.error(r.mark_of("drive_on_at"), "drive_on_at", "must be <= duration = " + fmt_num(s.duration),
               r.get("drive_on_at")->describe());
    duration_ = s.duration;
    list(r.get("operator"), "operator", [&](MapReader& k, const std::string&, double t) {
      OperatorKey o;
      o.t = t;
      k.vec<3>("force", o.force);
      k.vec<3>("torque", o.torque);
      s.operator_keys.push_back(o);
    });
    list(r.get("enabling"), "enabling", [&](MapReader& k, const std::string&, double t) {
      EnableKey e;
      e.t = t;
      int i = 0;
      if (k.choice("position", enable_names(), i, Req::required)) e.position = static_cast<Enable>(i);
      s.enabling.push_back(e);
    });
    list(r.get("pendant"), "pendant", [&](MapReader& k, const std::string&, double t) {
      PendantPress p;
      p.t = t;
      int i = 0;
      if (k.choice("button", button_names(), i, Req::required)) p.button = static_cast<Button>(i);
      s.pendant.push_back(p);
    });
    list(r.get("faults"), "faults", [&](MapReader& k, const std::string& path, double t) {
      FaultInjection f;
      f.t = t;
      fault(k, path, f);
      s.faults.push_back(f);
    });
    r.finish();
  }

 private:
  // Reads a list of keyed mappings with strictly increasing `t`.
  template <typename F>
  void list(const Node* n, const char* name, F per_item) {
    if (!n || n->is_null()) return;
    if (!n->is_sequence()) {
      d_.error(n->mark, name, "expected a sequence of keys {t: ..., ...}", n->describe());
      return;
    }
    bool have_prev = false;
    double prev = 0.0;
    for (std::size_t i = 0; i < n->items.size(); ++i) {
      std::string p = index_path(name, i);
      MapReader k(&n->items[i], p, d_);
      if (!k.ok()) continue;
      double t = 0.0;
      bool tok = k.num("t", t, Range::ge(0.0), Req::required) && k.get("t");
      if (tok) {
        const Node* tn = k.get("t");
        if (have_prev && !(t > prev)) {
          d_.error(tn->mark, join_path(p, "t"),
                   "times must strictly increase, previous key at t = " + fmt_num(prev), tn->describe());
        } else if (dur_ok_ && t > duration_) {
          d_.error(tn->mark, join_path(p, "t"), "after the end of the scenario, duration = " + fmt_num(duration_),
                   tn->describe());
        }
        if (!have_prev || t > prev) prev = t;
        have_prev = true;
      }
      per_item(k, p, t);
      k.finish();
    }
  }

  void fault(MapReader& k, const std::string& path, FaultInjection& f) {
    int ki = -1;
    bool kind_ok = k.choice("kind", kind_names(), ki, Req::required) && k.get("kind");
    if (kind_ok) f.kind = static_cast<FaultKind>(ki);
    k.num("duration", f.duration, Range::gt(0.0), Req::required);
    // Parameters: required for their kind, refused for the others.
    struct Param {
      const char* key;
      bool needed;
    };
    bool ch = kind_ok && (f.kind == FaultKind::sensor_stuck || f.kind == FaultKind::sensor_saturate);
    bool dl = kind_ok && f.kind == FaultKind::c4g_late;
    bool so = kind_ok && f.kind == FaultKind::slot_overrun;
    const Param params[] = {{"channel", ch}, {"delay_us", dl}, {"slot", so}, {"extra_us", so}};
    for (const Param& p : params) {
      const Node* n = k.get(p.key);
      if (!kind_ok) continue;  // kind already reported; do not guess its parameters
      if (!n && p.needed) {
        d_.error(k.mark(), join_path(path, p.key), std::string("missing required key for kind ") + to_string(f.kind),
                 "nothing");
      } else if (n && !p.needed) {
        d_.error(n->mark, join_path(path, p.key), std::string("not a parameter of kind ") + to_string(f.kind),
                 n->describe());
      }
    }
    if (ch) k.integer("channel", f.channel, 0, 5);
    if (dl) k.integer("delay_us", f.delay_us, 1, 10000000);
    if (so) {
      if (k.str("slot", f.slot, Req::optional, false) && k.get("slot") && !is_identifier(f.slot))
        d_.error(k.mark_of("slot"), join_path(path, "slot"), "expected a slot name (letters, digits, _)",
                 k.get("slot")->describe());
      k.integer("extra_us", f.extra_us, 1, 10000000);
    }
  }

  Diagnostics& d_;
  bool dur_ok_ = false;
  double duration_ = 0.0;
};

bool finish_load(const std::string& name, Scenario& out, Diagnostics& diag, std::size_t before, bool complete,
                 const Node& root) {
  if (!complete) return false;
  Scenario s;
  ScenarioLoader l(diag);
  l.load(root, s);
  if (diag.size() != before) return false;
  s.source = name;
  out = std::move(s);
  return true;
}

}  // namespace

bool load_scenario_string(const std::string& text, const std::string& name, Scenario& out, Diagnostics& diag) {
  return load_document(text, name, false, "scenario", diag, [&](const ParsedDocument& d) {
    return finish_load(d.name, out, diag, d.errors_before, d.complete, d.root);
  });
}

bool load_scenario(const std::string& path, Scenario& out, Diagnostics& diag) {
  return load_document(path, path, true, "scenario", diag, [&](const ParsedDocument& d) {
    return finish_load(d.name, out, diag, d.errors_before, d.complete, d.root);
  });
}

Vec6 operator_wrench_at(const Scenario& s, double t) {
  Vec6 w = Vec6::Zero();
  const std::vector<OperatorKey>& k = s.operator_keys;
  if (k.empty() || !(t >= k.front().t)) return w;  // before the first key (or NaN time)
  if (t >= k.back().t) {
    w << k.back().force, k.back().torque;
    return w;
  }
  // Binary search for the segment [k[i], k[i+1]) containing t.
  std::size_t lo = 0, hi = k.size() - 1;
  while (hi - lo > 1) {
    std::size_t mid = lo + (hi - lo) / 2;
    if (k[mid].t <= t) lo = mid;
    else hi = mid;
  }
  const OperatorKey& a = k[lo];
  const OperatorKey& b = k[hi];
  double u = (t - a.t) / (b.t - a.t);
  w.head<3>() = a.force + u * (b.force - a.force);
  w.tail<3>() = a.torque + u * (b.torque - a.torque);
  return w;
}

Enable enabling_at(const Scenario& s, double t) {
  Enable e = Enable::released;
  for (const EnableKey& k : s.enabling) {
    if (k.t <= t) e = k.position;
    else break;
  }
  return e;
}

}  // namespace wtp
