#include <gtest/gtest.h>

#include <sstream>
#include <string>
#include <vector>
#include <cmath>

#include "wtp/box/runlog.hpp"

using namespace wtp;

static std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string x;
  while (std::getline(ss, x, ',')) out.push_back(x);
  return out;
}

TEST(RunLog, HeaderHasEveryContractColumnInOrder) {
  const std::string h = csv_header();
  EXPECT_EQ(h.find(' '), std::string::npos);
  const char* documented[] = {"t", "state", "fault", "enable", "fh_x", "fh_y", "fh_z", "th_x", "th_y", "th_z",
                            "fw_x", "fw_y", "fw_z", "p_x", "p_y", "p_z", "q_w", "q_x", "q_y", "q_z",
                            "v_x", "v_y", "v_z", "w_x", "w_y", "w_z", "tcp_x", "tcp_y", "tcp_z",
                            "tcp_speed", "flange_speed", "damping", "wall_mu",
                            "q1", "q2", "q3", "q4", "q5", "q6", "dq1", "dq2", "dq3", "dq4", "dq5", "dq6",
                            "qa1", "qa2", "qa3", "qa4", "qa5", "qa6"};
  auto cols = split(h);
  ASSERT_GE(cols.size(), sizeof(documented) / sizeof(documented[0]));
  for (size_t i = 0; i < sizeof(documented) / sizeof(documented[0]); ++i) EXPECT_EQ(cols[i], documented[i]);
}

TEST(RunLog, RowMatchesHeaderAndValues) {
  CycleRecord r;
  r.t = 1.234;
  r.state = BoxState::guiding;
  r.fault = Fault::speed_limit;
  r.enable = Enable::center;
  r.fh[0] = 20.0;
  r.th[2] = -0.5;
  r.p[0] = 0.7971;
  r.qref[5] = -3.0;
  r.wall_mu = 0.008;
  r.segment = 2;
  r.f_contact = 15.25;
  char buf[4096];
  size_t n = csv_row(r, buf, sizeof buf);
  ASSERT_GT(n, 0u);
  ASSERT_EQ(buf[n - 1], '\n');
  std::string row(buf, n - 1);
  auto v = split(row);
  auto h = split(csv_header());
  ASSERT_EQ(v.size(), h.size());
  auto at = [&](const char* name) {
    for (size_t i = 0; i < h.size(); ++i)
      if (h[i] == name) return v[i];
    return std::string("<missing>");
  };
  EXPECT_EQ(at("t"), "1.2340");
  EXPECT_EQ(at("state"), "guiding");
  EXPECT_EQ(at("fault"), "speed_limit");
  EXPECT_EQ(at("enable"), "center");
  EXPECT_EQ(at("fh_x"), "20");
  EXPECT_EQ(at("th_z"), "-0.5");
  EXPECT_EQ(at("p_x"), "0.7971");
  EXPECT_EQ(at("q6"), "-3");
  EXPECT_EQ(at("wall_mu"), "0.008");
  EXPECT_EQ(at("q_w"), "1");
  EXPECT_EQ(at("segment"), "2");
  EXPECT_EQ(at("f_contact"), "15.25");
  EXPECT_EQ(h.back(), "f_contact");  // appended after edge_force, the last column before it
  EXPECT_EQ(h[h.size() - 2], "edge_force");
}

TEST(RunLog, TooSmallBufferGivesZero) {
  CycleRecord r;
  char buf[16];
  EXPECT_EQ(csv_row(r, buf, sizeof buf), 0u);
}

TEST(RunLog, NumbersKeepNineSignificantDigits) {
  CycleRecord r;
  const double vals[] = {0.7971, -1.5707963267948966, 123456789.4, 0.000123456789123, 0.05, 9.9999999996,
                         1e-7, -2.5e12, 0.1, 1.0, 250.0, -0.0049};
  const char* want[] = {"0.7971", "-1.57079633", "123456789", "0.000123456789", "0.05", "10",
                        "1e-07", "-2.5e+12", "0.1", "1", "250", "-0.0049"};
  char buf[4096];
  auto h = split(csv_header());
  size_t col = 0;
  for (size_t i = 0; i < h.size(); ++i)
    if (h[i] == "fh_x") col = i;
  for (size_t k = 0; k < sizeof(vals) / sizeof(vals[0]); ++k) {
    r.fh[0] = vals[k];
    size_t n = csv_row(r, buf, sizeof buf);
    ASSERT_GT(n, 0u);
    auto v = split(std::string(buf, n - 1));
    EXPECT_EQ(v[col], want[k]) << vals[k];
    // And it reads back within 9 significant digits.
    EXPECT_NEAR(std::stod(v[col]), vals[k], std::fabs(vals[k]) * 5e-9);
  }
}
