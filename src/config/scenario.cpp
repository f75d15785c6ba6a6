// Scenario loader (config/scenario.md) and the pure evaluation helpers.
#include "wtp/config/scenario.hpp"

#include <cstring>

namespace wtp {

const char* to_string(FaultKind k) {
  static const char* const n[] = {"c4g_drop",          "c4g_late",        "sensor_stuck",    "sensor_saturate",
                                  "sensor_disconnect", "pendant_silence", "pendant_bad_crc", "slot_overrun",
                                  "c4g_reorder",       "c4g_drive_off",   "sensor_drift"};
  static_assert(sizeof n / sizeof n[0] == size_t(kFaultKindCount), "one name per fault kind");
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

// The four keyed lists, streamed item by item while parsing (their memory is the output's).
enum ListId { kOperator = 0, kEnabling, kPendant, kFaults, kLists };
const char* const kListNames[kLists] = {"operator", "enabling", "pendant", "faults"};

class ScenarioLoader {
 public:
  ScenarioLoader(Diagnostics& d, Scenario& s) : d_(d), s_(s) {}

  // Adds the streamed lists to `lim`; their items arrive through on_item() during the parse.
  void stream_lists(ParseLimits& lim) {
    for (int l = 0; l < kLists; ++l) {
      StreamedList sl;
      sl.path = kListNames[l];
      sl.max_items = kMaxScenarioKeys;
      sl.noun = std::string("keys in ") + kListNames[l];
      sl.on_item = [this, l](const Node& item, const std::string& path, std::size_t i) { on_item(l, item, path, i); };
      lim.lists.push_back(std::move(sl));
    }
    StreamedList tl;  // a hand's targets
    tl.path = "operator.targets";
    tl.max_items = kMaxScenarioKeys;
    tl.noun = "targets in operator.targets";
    tl.on_item = [this](const Node& item, const std::string& path, std::size_t i) { on_target(item, path, i); };
    lim.lists.push_back(std::move(tl));
  }

  // Everything but the lists' items, after the parse; then the checks that need `duration`.
  void load(const Node& root) {
    if (root.is_null()) {
      d_.error(root.mark, "(document)", "empty scenario", "nothing");
      return;
    }
    MapReader r(&root, "", d_);
    if (!r.ok()) return;
    bool dur_ok = r.num("duration", s_.duration, Range::gt(0.0), Req::required) && r.get("duration");
    if (dur_ok && s_.duration > kMaxScenarioDuration_s) {
      d_.error(r.mark_of("duration"), "duration",
               "must be in (0, " + fmt_num(kMaxScenarioDuration_s) + "]: a scenario lasts at most " +
                   fmt_num(kMaxScenarioDuration_s) + " s of simulated time",
               r.get("duration")->describe());
      dur_ok = false;
    }
    r.vec<6>("initial_joints", s_.initial_joints, Range::closed(-100.0, 100.0), Req::required);
    {
      const Node* n = r.get("noise");
      MapReader nr(n, "noise", d_, r.mark());
      if (nr.ok()) {
        nr.num("force", s_.noise.force, Range::closed(0.0, 1000.0));
        nr.num("torque", s_.noise.torque, Range::closed(0.0, 1000.0));
        nr.finish();
      }
    }
    if (const Node* n = r.get("true_tool")) {
      // The tool the simulated sensor carries (default: the configuration's).
      MapReader tr(n, "true_tool", d_, r.mark());
      if (tr.ok()) {
        s_.true_tool.given = true;
        tr.num("mass", s_.true_tool.mass, Range::closed(0.0, 100.0), Req::required);
        tr.vec<3>("com", s_.true_tool.com, Range::closed(-10.0, 10.0), Req::required);
        tr.finish();
      }
    }
    if (r.num("drive_on_at", s_.drive_on_at, Range::ge(0.0)) && r.get("drive_on_at") && dur_ok &&
        s_.drive_on_at > s_.duration)
      d_.error(r.mark_of("drive_on_at"), "drive_on_at", "must be <= duration = " + fmt_num(s_.duration),
               r.get("drive_on_at")->describe());
    surfaces(r.get("surfaces"));
    for (int l = 0; l < kLists; ++l) {
      const Node* n = r.get(kListNames[l]);
      if (l == kOperator && n && n->is_mapping()) {
        hand(*n);
        continue;
      }
      if (n && !n->is_null() && !n->is_sequence())
        d_.error(n->mark, kListNames[l],
                 l == kOperator ? "expected a sequence of keys {t: ..., force: ...} or a hand {model: hand, ...}"
                                : "expected a sequence of keys {t: ..., ...}",
                 n->describe());
    }
    r.finish();
    if (!dur_ok) return;
    for (int l = 0; l < kLists; ++l)
      for (const KeyTime& k : lists_[l].times)
        if (k.t > s_.duration)
          d_.error(k.mark, join_path(index_path(kListNames[l], k.index), "t"),
                   "after the end of the scenario, duration = " + fmt_num(s_.duration), fmt_num(k.t));
    for (const KeyTime& k : targets_.times)
      if (k.t > s_.duration)
        d_.error(k.mark, join_path(index_path("operator.targets", k.index), "t"),
                 "after the end of the scenario, duration = " + fmt_num(s_.duration), fmt_num(k.t));
  }

 private:
  struct KeyTime {
    uint32_t index;  // item index in its list
    Mark mark;       // position of its `t`
    double t;
  };
  struct ListState {
    bool have_prev = false;
    double prev = 0.0;
    std::vector<KeyTime> times;  // for the duration check after the parse
  };

  // One keyed mapping of a list, strictly increasing `t`.
  void on_item(int l, const Node& item, const std::string& p, std::size_t i) {
    ListState& st = lists_[l];
    MapReader k(&item, p, d_);
    if (!k.ok()) return;
    double t = 0.0;
    const bool tok = k.num("t", t, Range::ge(0.0), Req::required) && k.get("t");
    if (tok) {
      const Node* tn = k.get("t");
      if (st.have_prev && !(t > st.prev)) {
        d_.error(tn->mark, join_path(p, "t"), "times must strictly increase, previous key at t = " + fmt_num(st.prev),
                 tn->describe());
      } else {
        st.times.push_back(KeyTime{static_cast<uint32_t>(i), tn->mark, t});
      }
      if (!st.have_prev || t > st.prev) st.prev = t;
      st.have_prev = true;
    }
    switch (l) {
      case kOperator: {
        OperatorKey o;
        o.t = t;
        k.vec<3>("force", o.force);
        k.vec<3>("torque", o.torque);
        s_.operator_keys.push_back(o);
        break;
      }
      case kEnabling: {
        EnableKey e;
        e.t = t;
        int x = 0;
        if (k.choice("position", enable_names(), x, Req::required)) e.position = static_cast<Enable>(x);
        s_.enabling.push_back(e);
        break;
      }
      case kPendant: {
        PendantPress b;
        b.t = t;
        int x = 0;
        if (k.choice("button", button_names(), x, Req::required)) b.button = static_cast<Button>(x);
        s_.pendant.push_back(b);
        break;
      }
      default: {
        FaultInjection f;
        f.t = t;
        fault(k, p, f);
        s_.faults.push_back(f);
        break;
      }
    }
    k.finish();
  }

  // `operator: {model: hand, ...}` (README, "The hand"); its targets were streamed (on_target).
  void hand(const Node& n) {
    MapReader h(&n, "operator", d_);
    if (!h.ok()) return;
    HandSpec& x = s_.hand;
    x.enabled = true;
    int model = -1;
    h.choice("model", std::vector<std::string>{"hand"}, model, Req::required);
    h.num("mass", x.mass, Range::closed(0.0, 20.0));
    h.vec<3>("stiffness", x.stiffness, Range::closed(0.0, 1e5));
    h.vec<3>("damping", x.damping, Range::closed(0.0, 1e4));
    {
      MapReader tr(h.get("tremor"), "operator.tremor", d_, h.mark());
      if (tr.ok() && tr.present()) {
        tr.num("force", x.tremor.force, Range::closed(0.0, 100.0), Req::required);
        tr.num("hz", x.tremor.hz, Range::open_closed(0.0, 50.0), Req::required);
        tr.finish();
      }
    }
    const Node* t = h.get("targets");
    if (t && !t->is_null() && !t->is_sequence())
      d_.error(t->mark, "operator.targets", "expected a sequence of targets {t: ..., p: [x, y, z]}", t->describe());
    h.finish();
    // The hand grips P when the enabling device is first at center; the first move starts then.
    for (const EnableKey& e : s_.enabling)
      if (e.position == Enable::center) {
        x.grip_t = e.t;
        break;
      }
    if (!targets_.times.empty() && x.grip_t >= 0.0 && !(targets_.times.front().t > x.grip_t)) {
      const KeyTime& k = targets_.times.front();
      d_.error(k.mark, join_path(index_path("operator.targets", k.index), "t"),
               "must be after the grip (the first enabling key at center, t = " + fmt_num(x.grip_t) +
                   "): the first move starts there",
               fmt_num(k.t));
    }
  }

  // `surfaces:` a short list of planes {point, normal, stiffness, friction}.
  void surfaces(const Node* n) {
    if (n == nullptr || n->is_null()) return;
    if (!n->is_sequence()) {
      d_.error(n->mark, "surfaces",
               "expected a sequence of planes {point: [x, y, z], normal: [x, y, z], stiffness: N/m, friction: mu}",
               n->describe());
      return;
    }
    if (n->items.size() > kMaxSurfaces) {
      d_.error(n->items[kMaxSurfaces].mark, index_path("surfaces", kMaxSurfaces),
               "at most " + std::to_string(kMaxSurfaces) + " surfaces",
               "a sequence of " + std::to_string(n->items.size()));
      return;
    }
    for (std::size_t i = 0; i < n->items.size(); ++i) {
      const std::string p = index_path("surfaces", i);
      MapReader k(&n->items[i], p, d_);
      if (!k.ok()) continue;
      SurfaceSpec sf;
      k.vec<3>("point", sf.point, Range::closed(-10.0, 10.0), Req::required);
      const bool nok = k.vec<3>("normal", sf.normal, Range::closed(-1e3, 1e3), Req::required) && k.get("normal");
      k.num("stiffness", sf.stiffness_npm, Range::closed(100.0, 1e7), Req::required);
      k.num("friction", sf.friction, Range::closed(0.0, 2.0), Req::required);
      if (nok && !(sf.normal.norm() >= 1e-6)) {
        d_.error(k.mark_of("normal"), join_path(p, "normal"), "must not be zero (the direction out of the material)",
                 k.get("normal")->describe());
      } else if (nok) {
        sf.normal.normalize();
      }
      k.finish();
      s_.surfaces.push_back(sf);
    }
  }

  // One `operator.targets` item: {t, p}, strictly increasing t.
  void on_target(const Node& item, const std::string& p, std::size_t i) {
    MapReader k(&item, p, d_);
    if (!k.ok()) return;
    HandTarget g;
    const bool tok = k.num("t", g.t, Range::gt(0.0), Req::required) && k.get("t");
    if (tok) {
      const Node* tn = k.get("t");
      if (targets_.have_prev && !(g.t > targets_.prev)) {
        d_.error(tn->mark, join_path(p, "t"),
                 "times must strictly increase, previous target at t = " + fmt_num(targets_.prev), tn->describe());
      } else {
        targets_.times.push_back(KeyTime{static_cast<uint32_t>(i), tn->mark, g.t});
      }
      if (!targets_.have_prev || g.t > targets_.prev) targets_.prev = g.t;
      targets_.have_prev = true;
    }
    k.vec<3>("p", g.p, Range::closed(-10.0, 10.0), Req::required);
    s_.hand.targets.push_back(g);
    k.finish();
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
    bool dr = kind_ok && f.kind == FaultKind::sensor_drift;
    const Param params[] = {{"channel", ch}, {"delay_us", dl}, {"slot", so}, {"extra_us", so}, {"rate", dr}};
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
    if (dr) k.vec<6>("rate", f.rate, Range::closed(-100.0, 100.0), Req::optional);
  }

  Diagnostics& d_;
  Scenario& s_;
  ListState lists_[kLists];
  ListState targets_;  // operator.targets of a hand
};

}  // namespace

bool load_scenario_string(const std::string& text, const std::string& name, Scenario& out, Diagnostics& diag) {
  try {
    Scenario s;
    ScenarioLoader l(diag, s);
    ParseLimits lim = parse_limits(InputKind::scenario);
    l.stream_lists(lim);
    return load_document(text, name, lim, diag, [&](const ParsedDocument& d) {
      if (!d.complete) return false;
      l.load(d.root);
      if (diag.size() != d.errors_before) return false;
      s.source = d.name;
      out = std::move(s);
      return true;
    });
  } catch (...) {
    diag.file = name;
    diag.error(Mark{1, 1}, "(document)", "out of memory while loading the scenario", "too large");
    return false;
  }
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
