// ST-P3's trajectory sampler (stp3/utils/sampler.py), in the present ego frame (x forward, y left).

#include <algorithm>
#include <cmath>
#include <numeric>
#include <optional>
#include <random>
#include <sstream>

#include "fresnel.hpp"
#include "occ4d/planner/trajectory.hpp"

namespace occ4d::planner {
namespace {

constexpr double kPi = 3.14159265358979323846;

// std::uniform_real_distribution is implementation-defined; this is not, so a seed gives the same
// candidates on every platform (mt19937_64's sequence is fixed by the standard).
class Uniform {
 public:
  explicit Uniform(uint64_t seed) : rng_(seed) {}
  double operator()(double lo, double hi) { return lo + (hi - lo) * (double(rng_() >> 11) * 0x1.0p-53); }

 private:
  std::mt19937_64 rng_;
};

struct Draw {
  double accel = 0.0, speed = 0.0, alpha = 0.0;
  bool circle = false;
};

// Arc length travelled by t under constant acceleration from v, stopping (not reversing) at 0.
void arcLength(double v, double a, double t, double* s, double* speed) {
  if (a < 0.0 && v + a * t < 0.0) {
    *s = v * v / (-2.0 * a);
    *speed = 0.0;
  } else {
    *s = v * t + 0.5 * a * t * t;
    *speed = v + a * t;
  }
}

// Left-turning clothoid from the origin with heading 0, curvature kappa0 >= 0 at s = 0 and
// curvature rate c > 0: theta(s) = kappa0 s + c s^2 / 2. Completing the square maps it onto the
// standard Cornu spiral (A&S 7.3), so positions are exact at any s.
struct Clothoid {
  double kappa0, c, scale, S0, C0, cp, sp;
  Clothoid(double kappa0_, double c_) : kappa0(kappa0_), c(c_), scale(std::sqrt(kPi / c_)) {
    detail::fresnel(kappa0 / std::sqrt(kPi * c), &S0, &C0);
    const double phi0 = kappa0 * kappa0 / (2.0 * c);
    cp = std::cos(phi0), sp = std::sin(phi0);
  }
  void at(double s, double* x, double* y, double* theta) const {
    double S1, C1;
    detail::fresnel(std::sqrt(c / kPi) * (s + kappa0 / c), &S1, &C1);
    const double dC = C1 - C0, dS = S1 - S0;
    *x = scale * (cp * dC + sp * dS);
    *y = scale * (cp * dS - sp * dC);
    *theta = kappa0 * s + 0.5 * c * s * s;
  }
};

}  // namespace

Status EgoState::isValid() const {
  std::string why;
  if (!std::isfinite(speed) || speed < 0.0 || speed > 80.0)
    why = "ego speed must be in [0, 80] m/s";
  else if (!std::isfinite(curvature) || std::fabs(curvature) > 1.0)
    why = "ego curvature must be in [-1, 1] 1/m";
  else if (!std::isfinite(acceleration) || std::fabs(acceleration) > 20.0)
    why = "ego acceleration must be in [-20, 20] m/s^2";
  if (why.empty()) return Status::success();
  return Status::error(why);
}

std::vector<Candidate> sampleCandidates(const EgoState& ego, const std::vector<double>& times,
                                        const PlannerParams& p, uint64_t seed) {
  const int M = p.num_candidates;
  const int n_straight = int(M * p.straight_fraction);
  const int n_curves = M - n_straight;
  const int n_unmirrored = n_curves / 2;  // ST-P3: left_num curves keep the ego's turn, right_num mirrored

  // Five draws per candidate whatever its shape, so that the streams do not depend on the split.
  Uniform u(seed);
  std::vector<Draw> draws(M);
  for (Draw& d : draws) {
    d.accel = u(p.accel_min, p.accel_max);
    const double random_speed = u(0.0, p.speed_max);
    d.speed = u(0.0, 1.0) < p.random_speed_probability ? random_speed : ego.speed;
    d.alpha = u(p.clothoid_alpha_min, p.clothoid_alpha_max);
    d.circle = u(0.0, 1.0) < p.circle_probability;
  }

  // ST-P3 bends the unmirrored curves with the ego's curvature; with none, to the right.
  const double dir = ego.curvature > 0.0 ? 1.0 : -1.0;
  const double kappa_abs = std::fabs(ego.curvature);
  const double circle_k = std::max(kappa_abs, p.min_circle_curvature);

  std::vector<Candidate> out(M);
  for (int i = 0; i < M; ++i) {
    const Draw& d = draws[i];
    Candidate& cand = out[i];
    const bool straight = i < n_straight;
    cand.mirrored = !straight && i >= n_straight + n_unmirrored;
    cand.shape = straight ? CandidateShape::kStraight
                          : (d.circle ? CandidateShape::kCircle : CandidateShape::kClothoid);
    const double side = dir * (cand.mirrored ? -1.0 : 1.0);
    // ST-P3: alpha * fresnel(L / alpha), i.e. curvature rate pi / alpha^2.
    std::optional<Clothoid> spiral;
    if (cand.shape == CandidateShape::kClothoid) spiral.emplace(kappa_abs, kPi / (d.alpha * d.alpha));
    cand.trajectory.waypoints.resize(times.size());
    for (size_t j = 0; j < times.size(); ++j) {
      double s, v;
      arcLength(d.speed, d.accel, times[j], &s, &v);
      double x = s, y = 0.0, theta = 0.0;
      if (cand.shape == CandidateShape::kCircle) {
        const double k = circle_k;
        x = std::sin(k * s) / k;
        y = 2.0 * std::pow(std::sin(0.5 * k * s), 2) / k;  // 1 - cos without cancellation
        theta = k * s;
      } else if (cand.shape == CandidateShape::kClothoid) {
        spiral->at(s, &x, &y, &theta);
      }
      Waypoint& wp = cand.trajectory.waypoints[j];
      wp.t = times[j];
      wp.p_ego = {x, side * y};
      wp.heading = side * theta;
      wp.speed = v;
    }
  }

  // Sorted by final lateral offset, most left first (ST-P3 sorts by its rightward x, ascending).
  std::vector<int> order(M);
  std::iota(order.begin(), order.end(), 0);
  if (!times.empty()) {
    std::vector<double> final_y(M);
    for (int i = 0; i < M; ++i) final_y[i] = out[i].trajectory.waypoints.back().p_ego.y();
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return final_y[a] > final_y[b]; });
  }
  std::vector<Candidate> sorted;
  sorted.reserve(M);
  for (int i : order) sorted.push_back(std::move(out[i]));
  return sorted;
}

std::pair<size_t, size_t> commandRange(size_t n, std::optional<Command> command) {
  const size_t third = n / 3;
  if (!command) return {0, n};
  switch (*command) {
    case Command::kLeft:
      return {0, third};
    case Command::kForward:
      return {third, 2 * third};
    case Command::kRight:
      return {2 * third, n};
  }
  return {0, n};
}

void fillHeadingsFromPositions(Trajectory& trajectory) {
  Eigen::Vector2d prev = Eigen::Vector2d::Zero();
  double heading = 0.0;
  for (Waypoint& wp : trajectory.waypoints) {
    const Eigen::Vector2d d = wp.p_ego - prev;
    if (std::isnan(wp.heading)) {
      if (d.norm() > 1e-6) heading = std::atan2(d.y(), d.x());
      wp.heading = heading;
    } else {
      heading = wp.heading;
    }
    prev = wp.p_ego;
  }
}

}  // namespace occ4d::planner
