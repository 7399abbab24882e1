// The contact dashpots of docs/study.md §2: gamma_n v_n along the normal and gamma_t d(delta_t)/dt
// in the tangent plane (N s/m), present only while the pair touches. Being stiff at the study's
// parameters (gamma dt / m_eff = 5.5 for two 10 um spheres), they are integrated by the
// dissipative step (integrate/dissipative_step), which receives these coefficients.
#pragma once

namespace granudrum {

struct LinearDashpot {
  double gamma_n = 5e-5; ///< N s/m, normal
  double gamma_t = 5e-5; ///< N s/m, tangential

  double normal_coefficient() const { return gamma_n; }
  double tangential_coefficient() const { return gamma_t; }
};

} // namespace granudrum
