// The stability report (docs/study.md §4): omega dt and gamma dt / m_eff of the stiffest pairs
// against closed forms, the Verlet limit on the explicit springs only, and dt = "auto".
#include "granudrum/core/error.hpp"
#include "granudrum/integrate/stability.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace granudrum {
namespace {

// The study's smallest particle: 10 um, rho = 3500, k_n = 100, k_t = 80, gamma = 5e-5, dt = 1e-7.
StabilityInputs study(bool implicit_tangential) {
  StabilityInputs in;
  in.dt = 1e-7;
  in.min_radius = 5e-6;
  in.min_mass = 3500.0 * 4.0 / 3.0 * 3.14159265358979323846 * 125e-18;
  in.particle = {100.0, 80.0, 5e-5, 5e-5};
  in.wall = in.particle;
  in.implicit_tangential = implicit_tangential;
  return in;
}

const StabilityEntry& entry(const StabilityReport& r, const std::string& name) {
  for (const auto& e : r.entries) {
    if (e.name == name)
      return e;
  }
  ADD_FAILURE() << "no entry " << name;
  static const StabilityEntry none{};
  return none;
}

TEST(StabilityReport, StudyFiguresMatchTheClosedForms) {
  const StabilityInputs in = study(true);
  const StabilityReport r = stability_report(in);
  const double m = in.min_mass;
  // omega dt = sqrt(k / m_eff) dt with m_eff = m/2 (pair) or m (wall); tangential m_t = m_eff
  // / 3.5.
  EXPECT_NEAR(entry(r, "normal spring k_n (particle-particle)").value,
              std::sqrt(100.0 * 2.0 / m) * 1e-7, 1e-12);
  EXPECT_NEAR(entry(r, "tangential spring k_t (particle-particle)").value,
              std::sqrt(80.0 * 7.0 / m) * 1e-7, 1e-12);
  EXPECT_NEAR(entry(r, "normal dashpot gamma_n (particle-particle)").value, 5e-5 * 2.0 / m * 1e-7,
              1e-12);
  // The study's figure: gamma_n dt / m_eff = 5.5 for two 10 um spheres.
  EXPECT_NEAR(entry(r, "normal dashpot gamma_n (particle-particle)").value, 5.46, 0.01);
}

TEST(StabilityReport, ImplicitTangentialSpringHasNoVerletLimit) {
  const StabilityReport implicit = stability_report(study(true));
  const StabilityReport explicit_ = stability_report(study(false));
  // The tangential pair spring (omega dt = 1.75) is the stiffest; implicit, it does not count.
  EXPECT_NEAR(explicit_.max_omega_dt(), 1.75, 0.01);
  EXPECT_NEAR(implicit.max_omega_dt(), 1.045, 0.01); // the normal pair spring
  EXPECT_TRUE(entry(implicit, "tangential spring k_t (particle-particle)").implicit);
  EXPECT_NE(implicit.to_string().find("implicit: no Verlet limit"), std::string::npos);
  // The dashpot figure is the same either way: the implicit springs are not dashpots.
  EXPECT_DOUBLE_EQ(implicit.max_damping_dt(), explicit_.max_damping_dt());

  // A tangential spring 4x stiffer (omega dt = 3.5) is refused only when explicit.
  StabilityInputs stiff = study(false);
  stiff.particle.k_t = 320.0;
  EXPECT_THROW(stability_report(stiff).require_stable(), Error);
  stiff.implicit_tangential = true;
  EXPECT_NO_THROW(stability_report(stiff).require_stable());
}

TEST(StabilityReport, AutoTimeStepFollowsTheStiffestExplicitSpring) {
  const StabilityInputs in = study(true);
  const double m = in.min_mass;
  const double omega_n = std::sqrt(100.0 * 2.0 / m);
  EXPECT_NEAR(auto_time_step(in, 0.5), 0.5 * 2.0 / omega_n, 1e-20);
  const double omega_t = std::sqrt(80.0 * 7.0 / m);
  EXPECT_NEAR(auto_time_step(study(false), 0.5), 0.5 * 2.0 / omega_t, 1e-20);
  EXPECT_THROW(auto_time_step(in, 1.5), Error);
}

} // namespace
} // namespace granudrum
