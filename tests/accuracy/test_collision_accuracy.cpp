// Collision accuracy at the study's step dt = 1e-7 s (issue #15): restitution and contact
// duration of every pair of the study's classes and of each class on a wall, head-on against the
// closed form and oblique with friction against the contact's exact ODE, over 50 contact phases.
#include "support/collision_harness.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <vector>

namespace granudrum {
namespace {

using testing::StudyContact;

constexpr int phases = 50;

std::string case_name(const ::testing::TestParamInfo<StudyContact>& p) {
  return testing::contact_name(p.param);
}

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

// The moment of first contact moved uniformly through one step, (k + 0.5) / phases: a scheme's
// error depends on where in its step a contact begins, and the study's contacts begin anywhere.
double phase(int k) {
  return (k + 0.5) / phases;
}

class HeadOnAtStudyStep : public ::testing::TestWithParam<StudyContact> {};

TEST_P(HeadOnAtStudyStep, RestitutionAndDurationOverFiftyPhasesMatchClosedForm) {
  const StudyContact& c = GetParam();
  const auto ref = testing::head_on_reference(c);
  std::vector<double> e, duration_error;
  for (int k = 0; k < phases; ++k) {
    const auto m = testing::engine_impact(c, 0.0, testing::study_dt, phase(k));
    ASSERT_TRUE(m.separated) << "phase " << phase(k) << ": the contact did not end";
    e.push_back(m.normal_restitution);
    duration_error.push_back(m.overlap_duration / ref.overlap_duration - 1.0);
  }
  const auto se = testing::spread(e), sd = testing::spread(duration_error);
  const double worst_duration = std::max(std::abs(sd.min), std::abs(sd.max));
  RecordProperty("e_closed_form", num(ref.restitution));
  RecordProperty("e_mean", num(se.mean));
  RecordProperty("e_min", num(se.min));
  RecordProperty("e_max", num(se.max));
  RecordProperty("duration_closed_form_s", num(ref.overlap_duration));
  RecordProperty("duration_error_mean", num(sd.mean));
  RecordProperty("duration_error_worst", num(worst_duration));
  // Targets of issue #15: mean within 2 %, worst phase within 5 % (0.002 and 0.005 absolute
  // where e < 0.1); the duration within 5 %, mean and worst.
  EXPECT_NEAR(se.mean, ref.restitution,
              testing::restitution_tolerance(ref.restitution, 0.02, 0.002))
      << "mean e over " << phases << " phases, closed form " << ref.restitution;
  EXPECT_LE(se.worst_from(ref.restitution),
            testing::restitution_tolerance(ref.restitution, 0.05, 0.005))
      << "worst phase: e in [" << se.min << ", " << se.max << "], closed form " << ref.restitution;
  EXPECT_LE(std::abs(sd.mean), 0.05) << "mean relative error of the overlap duration, closed form "
                                     << ref.overlap_duration << " s";
  EXPECT_LE(worst_duration, 0.05) << "worst relative error of the overlap duration";
}

INSTANTIATE_TEST_SUITE_P(Study, HeadOnAtStudyStep, ::testing::ValuesIn(testing::study_contacts()),
                         case_name);

class ObliqueAtStudyStep : public ::testing::TestWithParam<StudyContact> {};

TEST_P(ObliqueAtStudyStep, TangentialRestitutionOverFiftyPhasesMatchesContactOde) {
  const StudyContact& c = GetParam();
  // h = 1e-11 s: tests/validation/test_collision_reference.cpp shows that halving it moves e_t
  // by < 1e-4, against tolerances of 0.003 and more here.
  const auto ref = testing::integrate_oblique_contact(
      testing::oblique_contact(c, testing::oblique_angle), 1e-11);
  std::vector<double> et, en;
  for (int k = 0; k < phases; ++k) {
    const auto m = testing::engine_impact(c, testing::oblique_angle, testing::study_dt, phase(k));
    ASSERT_TRUE(m.separated) << "phase " << phase(k) << ": the contact did not end";
    et.push_back(m.tangential_restitution);
    en.push_back(m.normal_restitution);
  }
  const auto st = testing::spread(et), sn = testing::spread(en);
  RecordProperty("et_reference", num(ref.tangential_restitution));
  RecordProperty("et_mean", num(st.mean));
  RecordProperty("et_min", num(st.min));
  RecordProperty("et_max", num(st.max));
  RecordProperty("en_reference", num(ref.normal_restitution));
  RecordProperty("en_mean", num(sn.mean));
  RecordProperty("en_min", num(sn.min));
  RecordProperty("en_max", num(sn.max));
  const double e_ref = ref.tangential_restitution;
  EXPECT_NEAR(st.mean, e_ref, testing::restitution_tolerance(e_ref, 0.02, 0.002))
      << "mean e_t over " << phases << " phases, reference " << e_ref;
  EXPECT_LE(st.worst_from(e_ref), testing::restitution_tolerance(e_ref, 0.05, 0.005))
      << "worst phase: e_t in [" << st.min << ", " << st.max << "], reference " << e_ref;
}

INSTANTIATE_TEST_SUITE_P(Study, ObliqueAtStudyStep, ::testing::ValuesIn(testing::study_contacts()),
                         case_name);

} // namespace
} // namespace granudrum
