#pragma once
// Fresnel integrals C(x) = int_0^x cos(pi t^2 / 2) dt, S(x) = int_0^x sin(pi t^2 / 2) dt, which
// place ST-P3's clothoid candidates exactly (stp3/utils/sampler.py calls scipy.special.fresnel).
// Internal to the planner.

namespace occ4d::planner::detail {

/// Absolute error below 1e-10 for all x (tested against direct quadrature).
void fresnel(double x, double* S, double* C);

}  // namespace occ4d::planner::detail
