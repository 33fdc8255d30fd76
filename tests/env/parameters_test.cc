// Tests of parameter validation and names (parameters.cc).
#include "wheelgait/parameters.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>

namespace wheelgait {
namespace {

std::string error_of(const std::function<void(Parameters&)>& change) {
  Parameters p;
  change(p);
  try {
    p.validate();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(Parameters, DefaultsAreTableIAndTableII) {
  const Parameters p;
  EXPECT_EQ(p.m_H, 1.0);
  EXPECT_EQ(p.m_L, 0.5);
  EXPECT_EQ(p.a, 0.5);
  EXPECT_EQ(p.b, 0.5);
  EXPECT_EQ(p.g, 9.81);
  EXPECT_EQ(p.k_d, 100);
  EXPECT_EQ(p.k_p, 2500);
  EXPECT_EQ(p.phi, 0.05);
  EXPECT_EQ(p.alpha, 0.5);
  EXPECT_EQ(p.T_set, 1.12842);
  EXPECT_EQ(p.r(), 1.0);
  EXPECT_NO_THROW(p.validate());
}

TEST(Parameters, YSetDependsOnTheGait) {
  Parameters p;
  EXPECT_NEAR(p.y_set(), 0.5 - 2 * M_PI, 1e-15);  // Sec. III-B
  p.gait = Gait::kNormal;
  EXPECT_EQ(p.y_set(), 0.5);
}

TEST(Parameters, BadValuesThrowNamingTheValue) {
  EXPECT_NE(error_of([](Parameters& p) { p.m_H = 0; }).find("m_H = 0"), std::string::npos);
  EXPECT_NE(error_of([](Parameters& p) { p.m_L = -1; }).find("m_L = -1"), std::string::npos);
  EXPECT_NE(error_of([](Parameters& p) { p.a = NAN; }).find("a = nan"), std::string::npos);
  EXPECT_NE(error_of([](Parameters& p) { p.b = INFINITY; }).find("b = inf"), std::string::npos);
  EXPECT_NE(error_of([](Parameters& p) { p.g = 0; }).find("g = 0"), std::string::npos);
  EXPECT_NE(error_of([](Parameters& p) { p.k_p = -5; }).find("k_p = -5"), std::string::npos);
  EXPECT_NE(error_of([](Parameters& p) { p.k_d = 0; }).find("k_d = 0"), std::string::npos);
  EXPECT_NE(error_of([](Parameters& p) { p.T_set = 0; }).find("T_set = 0"), std::string::npos);
  EXPECT_NE(error_of([](Parameters& p) { p.alpha = 0; }).find("alpha = 0"), std::string::npos);
  EXPECT_NE(error_of([](Parameters& p) { p.alpha = 3.2; }).find("alpha = 3.2"), std::string::npos);
  EXPECT_NE(error_of([](Parameters& p) { p.phi = 2; }).find("phi = 2"), std::string::npos);
  EXPECT_EQ(error_of([](Parameters& p) { p.phi = -0.1; }), "");  // uphill is allowed
}

TEST(Parameters, NamesRoundTrip) {
  EXPECT_EQ(parse_gait(to_string(Gait::kWheel)), Gait::kWheel);
  EXPECT_EQ(parse_gait(to_string(Gait::kNormal)), Gait::kNormal);
  EXPECT_EQ(parse_controller(to_string(ControllerKind::kBaseline)), ControllerKind::kBaseline);
  EXPECT_EQ(parse_controller(to_string(ControllerKind::kNone)), ControllerKind::kNone);
  EXPECT_THROW(parse_gait("hop"), std::invalid_argument);
  EXPECT_THROW(parse_controller("pid"), std::invalid_argument);
}

TEST(Parameters, DegenerateValuesThatPinAWorkerAreRefused) {
  // Finding 2: each of these was accepted and one stride took seconds to minutes.
  EXPECT_NE(error_of([](Parameters& p) {
              p.m_H = 3.05e-5;
            }).find("invalid m_H = 3.0499999999999999e-05: must be in [0.01, 100] kg"),
            std::string::npos);
  EXPECT_NE(error_of([](Parameters& p) { p.b = 4.1e-25; }).find("invalid b = 4."),
            std::string::npos);
  EXPECT_NE(error_of([](Parameters& p) { p.k_d = 1e7; }).find("k_d = 10000000"), std::string::npos);
  EXPECT_NE(error_of([](Parameters& p) { p.k_p = 1e9; }).find("k_p = 1000000000"),
            std::string::npos);
  EXPECT_NE(error_of([](Parameters& p) { p.g = 1000; }).find("g = 1000"), std::string::npos);
  EXPECT_NE(error_of([](Parameters& p) { p.m_L = 1e3; }).find("m_L = 1000"), std::string::npos);
  EXPECT_NE(error_of([](Parameters& p) { p.a = 0.01, p.b = 5; }).find("a / b = 0.002"),
            std::string::npos);
  EXPECT_NE(error_of([](Parameters& p) { p.m_H = 50, p.m_L = 0.1; }).find("m_H / m_L = 500"),
            std::string::npos);
  EXPECT_NE(error_of([](Parameters& p) { p.T_set = 1e6; }).find("T_set = 1000000"),
            std::string::npos);
  // The ends of the ranges are allowed.
  EXPECT_EQ(error_of([](Parameters& p) { p.m_H = 100, p.m_L = 1; }), "");
  EXPECT_EQ(error_of([](Parameters& p) { p.g = 1.62; }), "");  // the Moon
  EXPECT_EQ(error_of([](Parameters& p) { p.k_p = 1e5, p.k_d = 1e3; }), "");
}

}  // namespace
}  // namespace wheelgait
