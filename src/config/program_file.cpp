// Program file: loader, serializer and atomic writer (CONTRACT section 8).
#include "wtp/program_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace wtp {

namespace {

// --------------------------------------------------------------------- loader

void read_points(const Node* n, const char* name, std::vector<ProgramPoint>& out, Diagnostics& d) {
  if (!n || n->is_null()) return;
  if (!n->is_sequence()) {
    d.error(n->mark, name, "expected a sequence of points {t, joints, tcp, quat}", n->describe());
    return;
  }
  out.reserve(n->items.size());
  bool have_prev = false;
  double prev = 0.0;
  for (std::size_t i = 0; i < n->items.size(); ++i) {
    std::string p = index_path(name, i);
    MapReader r(&n->items[i], p, d);
    if (!r.ok()) continue;
    ProgramPoint pt;
    bool tok = r.num("t", pt.t_s, Range::ge(0.0), Req::required) && r.get("t");
    r.vec<6>("joints", pt.joints, Range::closed(-100.0, 100.0), Req::required);
    r.vec<3>("tcp", pt.tcp, Range::closed(-100.0, 100.0), Req::required);
    Eigen::Matrix<double, 4, 1> q;
    if (r.vec<4>("quat", q, Range::closed(-1.0 - kProgramQuatTolerance, 1.0 + kProgramQuatTolerance), Req::required) &&
        r.get("quat")) {
      double norm = q.norm();
      if (!(std::fabs(norm - 1.0) <= kProgramQuatTolerance)) {
        d.error(r.mark_of("quat"), join_path(p, "quat"),
                "must be a unit quaternion [w, x, y, z] (norm within 1e-6 of 1, norm is " + fmt_num(norm) + ")",
                r.get("quat")->describe());
      } else {
        pt.quat = Quat(q[0], q[1], q[2], q[3]);  // kept as written (no renormalisation: exact round trip)
      }
    }
    r.finish();
    if (tok) {
      if (have_prev && pt.t_s < prev)
        d.error(r.mark_of("t"), join_path(p, "t"), "times must not decrease, previous t = " + fmt_num(prev),
                r.get("t")->describe());
      prev = std::max(prev, pt.t_s);
      have_prev = true;
    }
    out.push_back(pt);
  }
}

bool finish_load(const std::string& name, Program& out, Diagnostics& d, std::size_t before, bool complete,
                 const Node& root) {
  if (!complete) return false;
  if (root.is_null()) {
    d.error(root.mark, "(document)", "empty program file", "nothing");
    return false;
  }
  (void)name;
  Program p;
  MapReader r(&root, "", d);
  if (r.ok()) {
    int m = 0;
    if (r.choice("robot", std::vector<std::string>{"comau_smart_six"}, m, Req::required)) p.robot = "comau_smart_six";
    r.str("created", p.created);
    const Node* pts = r.get("points", Req::required);
    read_points(pts, "points", p.points, d);
    read_points(r.get("path"), "path", p.path, d);
    r.finish();
  }
  if (d.size() != before) return false;
  out = std::move(p);
  return true;
}

// ------------------------------------------------------------------ serializer

void put_num(std::string& s, double v) {
  char buf[40];
  if (std::isnan(v)) std::snprintf(buf, sizeof buf, ".nan");
  else if (std::isinf(v)) std::snprintf(buf, sizeof buf, v > 0 ? ".inf" : "-.inf");
  else std::snprintf(buf, sizeof buf, "%.17g", v);
  s += buf;
}

template <typename V>
void put_list(std::string& s, const V& v, int n) {
  s += '[';
  for (int i = 0; i < n; ++i) {
    if (i) s += ", ";
    put_num(s, v[i]);
  }
  s += ']';
}

// Plain if it is a safe token (e.g. an ISO timestamp), else a double-quoted YAML string.
void put_str(std::string& s, const std::string& v) {
  auto alnum = [](char c) { return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9'); };
  bool plain = !v.empty() && (alnum(v[0]) || v[0] == '_') && v.back() != ':' && v != "null" && v != "Null" &&
               v != "NULL";
  for (char c : v)
    if (!(alnum(c) || c == '_' || c == '-' || c == ':' || c == '.' || c == '+')) plain = false;
  if (plain) {
    s += v;
    return;
  }
  s += '"';
  for (unsigned char c : v) {
    if (c == '"' || c == '\\') {
      s += '\\';
      s += static_cast<char>(c);
    } else if (c < 0x20 || c == 0x7f) {
      char b[8];
      std::snprintf(b, sizeof b, "\\x%02x", c);
      s += b;
    } else {
      s += static_cast<char>(c);
    }
  }
  s += '"';
}

void put_points(std::string& s, const char* name, const std::vector<ProgramPoint>& v) {
  s += name;
  if (v.empty()) {
    s += ": []\n";
    return;
  }
  s += ":\n";
  for (const ProgramPoint& p : v) {
    s += "  - {t: ";
    put_num(s, p.t_s);
    s += ", joints: ";
    put_list(s, p.joints, 6);
    s += ", tcp: ";
    put_list(s, p.tcp, 3);
    s += ", quat: ";
    const double q[4] = {p.quat.w(), p.quat.x(), p.quat.y(), p.quat.z()};
    put_list(s, q, 4);
    s += "}\n";
  }
}

std::string errno_text(const char* what, const std::string& path) {
  return std::string(what) + " " + path + ": " + std::strerror(errno);
}

}  // namespace

bool load_program_string(const std::string& text, const std::string& name, Program& out, Diagnostics& diag) {
  return load_document(text, name, false, "program", diag, [&](const ParsedDocument& d) {
    return finish_load(d.name, out, diag, d.errors_before, d.complete, d.root);
  });
}

bool load_program(const std::string& path, Program& out, Diagnostics& diag) {
  return load_document(path, path, true, "program", diag, [&](const ParsedDocument& d) {
    return finish_load(d.name, out, diag, d.errors_before, d.complete, d.root);
  });
}

std::string serialize_program(const Program& p) {
  std::string s;
  try {
    s.reserve(128 + 200 * (p.points.size() + p.path.size()));
    s += "# wtp taught program (CONTRACT section 8): t s, joints rad, tcp m (world), quat [w, x, y, z]\n";
    s += "robot: ";
    put_str(s, p.robot);
    s += "\ncreated: ";
    put_str(s, p.created);
    s += '\n';
    put_points(s, "points", p.points);
    put_points(s, "path", p.path);
  } catch (...) {
    s.clear();
  }
  return s;
}

bool write_file_atomic(const std::string& path, const std::string& content, std::string* err) {
  static std::atomic<unsigned> counter{0};
  std::string tmp;
  try {
    std::size_t slash = path.find_last_of('/');
    std::string dir = slash == std::string::npos ? std::string(".") : (slash == 0 ? std::string("/") : path.substr(0, slash));
    std::string base = slash == std::string::npos ? path : path.substr(slash + 1);
    if (base.empty()) {
      if (err) *err = "not a file name: " + path;
      return false;
    }
    tmp = (slash == std::string::npos ? std::string() : path.substr(0, slash + 1)) + "." + base + ".tmp." +
          std::to_string(static_cast<long>(getpid())) + "." + std::to_string(counter.fetch_add(1));
    int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (fd < 0) {
      if (err) *err = errno_text("cannot create", tmp);
      return false;
    }
    const char* p = content.data();
    std::size_t left = content.size();
    while (left > 0) {
      ssize_t n = ::write(fd, p, left);
      if (n < 0) {
        if (errno == EINTR) continue;
        if (err) *err = errno_text("cannot write", tmp);
        ::close(fd);
        ::unlink(tmp.c_str());
        return false;
      }
      p += n;
      left -= static_cast<std::size_t>(n);
    }
    if (::fsync(fd) != 0) {
      if (err) *err = errno_text("cannot fsync", tmp);
      ::close(fd);
      ::unlink(tmp.c_str());
      return false;
    }
    if (::close(fd) != 0) {
      if (err) *err = errno_text("cannot close", tmp);
      ::unlink(tmp.c_str());
      return false;
    }
    if (::rename(tmp.c_str(), path.c_str()) != 0) {
      if (err) *err = errno_text("cannot rename onto", path);
      ::unlink(tmp.c_str());
      return false;
    }
    int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dfd < 0) {
      if (err) *err = errno_text("cannot open directory", dir);
      return false;  // the new file is in place; only its durability is unknown
    }
    int rc = ::fsync(dfd);
    int e = errno;
    ::close(dfd);
    if (rc != 0 && e != EINVAL) {  // some filesystems do not fsync directories
      errno = e;
      if (err) *err = errno_text("cannot fsync directory", dir);
      return false;
    }
    return true;
  } catch (...) {
    if (!tmp.empty()) ::unlink(tmp.c_str());
    if (err) *err = "out of memory";
    return false;
  }
}

bool write_program_atomic(const std::string& path, const Program& p, std::string* err) {
  std::string text = serialize_program(p);
  if (text.empty()) {
    if (err) *err = "out of memory";
    return false;
  }
  return write_file_atomic(path, text, err);
}

}  // namespace wtp
