// Collision accuracy at the study's step dt = 1e-7 s: restitution and contact duration of every
// pair of the study's classes and of each class on a wall, head-on against the closed form of the
// clamped spring-dashpot (Schwager & Poschel 2007), over 50 contact phases.
#include "support/collision_harness.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <vector>

namespace granudrum {
namespace {

using testing::StudyContact;

constexpr int phases = 50;

using testing::case_name;
using testing::num;

double phase(int k) {
  return testing::contact_phase(k, phases);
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

} // namespace
} // namespace granudrum
