#include <gtest/gtest.h>

#include <cmath>

#include "fresnel.hpp"

namespace {

// Independent reference: composite Simpson in long double with 1e-4 steps (phase change per step
// < 0.03 rad up to x = 30), error far below the 1e-10 the fast version promises.
void simpson(double x, long double* S, long double* C) {
  const long double pi = 3.141592653589793238462643383279L;
  const int n = std::max(2, int(std::ceil(std::fabs(x) / 1e-4)) & ~1) + 2;
  const long double h = (long double)x / n;
  long double s = 0, c = 0;
  for (int i = 0; i <= n; ++i) {
    const long double t = i * h, ph = 0.5L * pi * t * t;
    const long double w = (i == 0 || i == n) ? 1 : (i % 2 ? 4 : 2);
    s += w * std::sin(ph);
    c += w * std::cos(ph);
  }
  *S = s * h / 3;
  *C = c * h / 3;
}

TEST(Fresnel, KnownValues) {
  double S, C;
  occ4d::planner::detail::fresnel(1.0, &S, &C);
  // Abramowitz & Stegun table 7.7.
  EXPECT_NEAR(C, 0.7798934004, 1e-9);
  EXPECT_NEAR(S, 0.4382591474, 1e-9);
  occ4d::planner::detail::fresnel(0.0, &S, &C);
  EXPECT_EQ(C, 0.0);
  EXPECT_EQ(S, 0.0);
  occ4d::planner::detail::fresnel(1e4, &S, &C);
  EXPECT_NEAR(C, 0.5, 1e-4);
  EXPECT_NEAR(S, 0.5, 1e-4);
}

TEST(Fresnel, MatchesQuadratureAcrossTableAndAsymptoticRanges) {
  for (double x :
       {0.013, 0.3, 0.999, 1.7, 2.5, 3.3, 4.9, 5.999, 6.0, 6.001, 7.5, 11.0, 19.3, 29.0, -2.2, -8.0}) {
    double S, C;
    long double rS, rC;
    occ4d::planner::detail::fresnel(x, &S, &C);
    simpson(x, &rS, &rC);
    EXPECT_NEAR(C, double(rC), 1e-10) << "x=" << x;
    EXPECT_NEAR(S, double(rS), 1e-10) << "x=" << x;
  }
}

}  // namespace
