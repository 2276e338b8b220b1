#include "fresnel.hpp"

#include <cmath>
#include <vector>

namespace occ4d::planner::detail {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Below kTableMax a table with cubic Hermite interpolation (the derivatives cos / sin(pi x^2 / 2)
// are exact); above, the asymptotic expansion, whose terms are < 1e-13 there.
constexpr double kTableMax = 6.0;
constexpr int kPerUnit = 1024;
constexpr int kNodes = int(kTableMax) * kPerUnit + 1;

struct Table {
  std::vector<double> C, S, dC, dS;  // values and derivatives at the nodes
  Table() : C(kNodes), S(kNodes), dC(kNodes), dS(kNodes) {
    // 5-point Gauss-Legendre on each step of 1/1024: the phase changes by < 0.02 rad per step,
    // so each step is exact to rounding; long double keeps the running sum from drifting.
    static const double node[5] = {0.0, -0.5384693101056831, 0.5384693101056831, -0.9061798459386640,
                                   0.9061798459386640};
    static const double weight[5] = {0.5688888888888889, 0.4786286704993665, 0.4786286704993665,
                                     0.2369268850561891, 0.2369268850561891};
    const double h = 1.0 / kPerUnit;
    long double c = 0.0L, s = 0.0L;
    C[0] = S[0] = 0.0;
    for (int i = 1; i < kNodes; ++i) {
      const double a = (i - 1) * h;
      for (int k = 0; k < 5; ++k) {
        const double x = a + 0.5 * h * (1.0 + node[k]);
        const double ph = 0.5 * kPi * x * x;
        c += 0.5L * h * weight[k] * std::cos(ph);
        s += 0.5L * h * weight[k] * std::sin(ph);
      }
      C[i] = double(c);
      S[i] = double(s);
    }
    for (int i = 0; i < kNodes; ++i) {
      const double x = i * h, ph = 0.5 * kPi * x * x;
      dC[i] = std::cos(ph);
      dS[i] = std::sin(ph);
    }
  }
};

const Table& table() {
  static const Table t;  // thread-safe one-time build (~1 ms)
  return t;
}

void asymptotic(double x, double* S, double* C) {
  // A&S 7.3.9-7.3.10 with the auxiliary functions f, g expanded as in A&S 7.3.27-7.3.28.
  const double z = kPi * x * x;
  const double z2inv = 1.0 / (z * z);
  double f = 0.0, g = 0.0, tf = 1.0, tg = 1.0;
  for (int n = 0; n < 7; ++n) {
    f += tf;
    g += tg;
    // (4n+3)!! / (4n-1)!! = (4n+1)(4n+3); (4n+5)!! / (4n+1)!! = (4n+3)(4n+5)
    tf *= -double((4 * n + 1) * (4 * n + 3)) * z2inv;
    tg *= -double((4 * n + 3) * (4 * n + 5)) * z2inv;
  }
  f /= kPi * x;
  g /= kPi * kPi * x * x * x;
  const double ph = 0.5 * kPi * x * x;
  const double sn = std::sin(ph), cs = std::cos(ph);
  *C = 0.5 + f * sn - g * cs;
  *S = 0.5 - f * cs - g * sn;
}

}  // namespace

void fresnel(double x, double* S, double* C) {
  const double sign = x < 0.0 ? -1.0 : 1.0;
  const double ax = std::fabs(x);
  if (ax >= kTableMax) {
    asymptotic(ax, S, C);
  } else {
    const Table& t = table();
    const double u = ax * kPerUnit;
    int i = int(u);
    if (i >= kNodes - 1) i = kNodes - 2;
    const double s = u - i, h = 1.0 / kPerUnit;
    // Cubic Hermite basis.
    const double s2 = s * s, s3 = s2 * s;
    const double h00 = 2 * s3 - 3 * s2 + 1, h10 = s3 - 2 * s2 + s, h01 = -2 * s3 + 3 * s2, h11 = s3 - s2;
    *C = h00 * t.C[i] + h10 * h * t.dC[i] + h01 * t.C[i + 1] + h11 * h * t.dC[i + 1];
    *S = h00 * t.S[i] + h10 * h * t.dS[i] + h01 * t.S[i + 1] + h11 * h * t.dS[i + 1];
  }
  *C *= sign;
  *S *= sign;
}

}  // namespace occ4d::planner::detail
