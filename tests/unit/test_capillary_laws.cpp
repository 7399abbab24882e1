// The capillary and lubrication laws of one pair (docs/study.md §3), each against its closed form
// written out here from the study (Richefeu), the paper's own variables (Willett) and docs/study.md
// §3 (lubrication), never against an earlier output of the code.
//
// Tolerance: the references evaluate the same elementary functions (exp, sqrt, cbrt, cos) in a
// different order, so the two agree to a few ulps; 1e-13 relative leaves a factor ~500 for that
// and still catches any wrong factor, exponent or radius combination (the smallest change that
// matters, e.g. R' versus R or r^(-1/2) versus r^(-1), changes the force by > 1e-3 at the size
// ratios used).
#include "granudrum/liquid/liquid_model.hpp"
#include "granudrum/models/capillary_richefeu.hpp"
#include "granudrum/models/capillary_willett.hpp"
#include "granudrum/models/lubrication.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

namespace granudrum {
namespace {

constexpr double pi_ = std::numbers::pi;
constexpr double rel_tol = 1e-13;

double sphere_volume(double r) {
  return 4.0 / 3.0 * pi_ * r * r * r;
}

// ---- Richefeu, docs/study.md §3, written from the study's own symbols
// ------------------------------
struct RichefeuReference {
  double gamma_s, theta;
  double kappa() const { return 2.0 * pi_ * gamma_s * std::cos(theta); }
  double d_rupt(double v_b) const { return (1.0 + theta / 2.0) * std::pow(v_b, 1.0 / 3.0); }
  double lambda(double v_b, double ri, double rj) const {
    const double r = std::max(ri / rj, rj / ri);
    const double r_prime = 2.0 * ri * rj / (ri + rj);
    return 0.9 * std::pow(r, -0.5) * std::sqrt(v_b / r_prime);
  }
  double force(double gap, double ri, double rj, double v_b) const {
    const double R = std::sqrt(ri * rj);
    if (gap < 0.0)
      return -kappa() * R;
    if (gap > d_rupt(v_b))
      return 0.0;
    return -kappa() * R * std::exp(-gap / lambda(v_b, ri, rj));
  }
};

struct Pair {
  double ri, rj;
};

// The study's 10 um particles (R = 5 um) against partners of size ratio 1, 2 and 5, in both orders.
std::vector<Pair> pairs() {
  const double r = 5e-6;
  return {{r, r}, {r, 2.0 * r}, {2.0 * r, r}, {r, 5.0 * r}, {5.0 * r, r}};
}

// Bridge volumes: half, one and four times the study's V_l = 0.09 V_g of the smaller sphere.
std::vector<double> volumes(const Pair& p) {
  const double vl = 0.09 * sphere_volume(std::min(p.ri, p.rj));
  return {0.5 * vl, vl, 4.0 * vl};
}

void expect_rel(double got, double want, double tol, const char* what) {
  EXPECT_NEAR(got, want, tol * std::abs(want)) << what;
}

TEST(CapillaryRichefeu, ForceGapCurveMatchesSpecFormula) {
  for (const double theta : {0.0, 0.0698, 0.5}) {
    RichefeuCapillary law;
    law.surface_tension = 0.072;
    law.contact_angle = theta;
    const RichefeuReference ref{0.072, theta};
    expect_rel(law.kappa(), 2.0 * pi_ * 0.072 * std::cos(theta), rel_tol,
               "kappa = 2 pi gamma_s cos theta");
    for (const Pair& p : pairs()) {
      for (const double vb : volumes(p)) {
        const double d = ref.d_rupt(vb);
        expect_rel(law.rupture_distance(vb, p.ri, p.rj), d, rel_tol,
                   "d_rupt = (1 + theta/2) V_b^(1/3)");
        expect_rel(law.decay_length(vb, p.ri, p.rj), ref.lambda(vb, p.ri, p.rj), rel_tol, "lambda");
        // The curve from deep contact to just below rupture.
        for (const double frac :
             {-0.01, -1e-6, 0.0, 1e-9, 0.05, 0.2, 0.5, 0.8, 0.999, 1.0 - 1e-12}) {
          const double gap = frac * d;
          expect_rel(law.force(gap, p.ri, p.rj, vb), ref.force(gap, p.ri, p.rj, vb), rel_tol,
                     "f_c(gap)");
          EXPECT_LT(law.force(gap, p.ri, p.rj, vb), 0.0) << "attractive up to d_rupt";
        }
      }
    }
  }
}

TEST(CapillaryRichefeu, ExactlyZeroBeyondRuptureAndContinuousAtContact) {
  RichefeuCapillary law;
  law.surface_tension = 0.072;
  law.contact_angle = 0.0698;
  const RichefeuReference ref{0.072, 0.0698};
  for (const Pair& p : pairs()) {
    const double R = std::sqrt(p.ri * p.rj);
    for (const double vb : volumes(p)) {
      // The boundary itself is taken at the law's own d_rupt (checked against the formula
      // above to 1e-13): the reference's pow(V, 1/3) and the law's cbrt(V) may differ by an ulp.
      const double d = law.rupture_distance(vb, p.ri, p.rj);
      expect_rel(d, ref.d_rupt(vb), rel_tol, "d_rupt");
      // Zero (exactly, not small) as soon as the gap exceeds d_rupt, and far beyond.
      EXPECT_EQ(law.force(std::nextafter(d, 1.0), p.ri, p.rj, vb), 0.0);
      EXPECT_EQ(law.force(d * (1.0 + 1e-9), p.ri, p.rj, vb), 0.0);
      EXPECT_EQ(law.force(10.0 * d, p.ri, p.rj, vb), 0.0);
      // At d_rupt itself the bridge still pulls with kappa R exp(-d_rupt/lambda).
      expect_rel(law.force(d, p.ri, p.rj, vb),
                 -ref.kappa() * R * std::exp(-d / ref.lambda(vb, p.ri, p.rj)), rel_tol,
                 "f_c(d_rupt)");
      // Continuity at contact: the contact value -kappa R equals the limit from the open side,
      // and the one-sided slope there is kappa R / lambda (the law's 'stiffness').
      const double f_in = law.force(-1e-12, p.ri, p.rj, vb);
      const double f_0 = law.force(0.0, p.ri, p.rj, vb);
      expect_rel(f_in, -ref.kappa() * R, rel_tol, "f_c in contact = -kappa R");
      expect_rel(f_0, f_in, rel_tol, "f_c continuous at gap 0");
      const double lambda = ref.lambda(vb, p.ri, p.rj);
      const double h = 1e-7 * lambda;
      EXPECT_NEAR(law.force(h, p.ri, p.rj, vb), f_in, 2e-7 * std::abs(f_in))
          << "f_c(0+) -> -kappa R";
      expect_rel(law.stiffness(p.ri, p.rj, vb), ref.kappa() * R / lambda, rel_tol,
                 "|df/dgap| at contact");
      // Numerical slope of the reference at 0+ (one-sided difference over 2h of the closed
      // form, truncation error h/lambda = 1e-4 relative at h = 1e-4 lambda).
      const double hh = 1e-4 * lambda;
      const double slope =
          (ref.force(2.0 * hh, p.ri, p.rj, vb) - ref.force(0.0, p.ri, p.rj, vb)) / (2.0 * hh);
      EXPECT_NEAR(law.stiffness(p.ri, p.rj, vb), slope, 1e-3 * slope);
    }
  }
}

TEST(CapillaryRichefeu, SizeRatioEntersThroughGeometricMeanAndDecayLength) {
  // Hand-worked: R_i = 5 um, R_j = 25 um (r = 5), V_b = 1e-16 m^3, gamma_s = 0.072, theta = 0.
  // R = sqrt(125e-12) = 1.118034e-5 m; R' = 2*5*25/30 um = 8.333333 um;
  // lambda = 0.9 / sqrt(5) * sqrt(1e-16 / 8.333333e-6) = 0.402492 * 3.4641016e-6 = 1.394274e-6 m;
  // kappa R = 2 pi 0.072 * 1.118034e-5 = 5.0578666e-6 N.
  RichefeuCapillary law;
  law.surface_tension = 0.072;
  law.contact_angle = 0.0;
  EXPECT_NEAR(law.decay_length(1e-16, 5e-6, 25e-6), 1.394274005e-6, 1e-15);
  EXPECT_NEAR(law.force(-1e-9, 5e-6, 25e-6, 1e-16), -5.0578666063e-6, 1e-15);
  // Symmetric in i and j.
  EXPECT_EQ(law.force(1e-6, 5e-6, 25e-6, 1e-16), law.force(1e-6, 25e-6, 5e-6, 1e-16));
}

// ---- Willett et al., Langmuir 16 (2000) 9396, in the paper's scaled variables -------------
// F = 2 pi R* gamma_s cos theta / (1 + 2.1 S+ + 10 S+^2), S+ = (S/2) sqrt(R*/V), R* the
// Derjaguin radius 2 R_i R_j/(R_i + R_j); rupture at S_c = (1 + theta/2)(V^(1/3) + 0.1 V^(2/3)/R*)
// (the header's form, from the same paper).
struct WillettReference {
  double gamma_s, theta;
  static double r_star(double ri, double rj) { return 2.0 * ri * rj / (ri + rj); }
  double s_c(double v, double ri, double rj) const {
    return (1.0 + 0.5 * theta) * (std::cbrt(v) + 0.1 * std::pow(v, 2.0 / 3.0) / r_star(ri, rj));
  }
  double force(double gap, double ri, double rj, double v) const {
    const double rs = r_star(ri, rj);
    const double f0 = -2.0 * pi_ * rs * gamma_s * std::cos(theta);
    if (gap <= 0.0)
      return f0;
    if (gap > s_c(v, ri, rj))
      return 0.0;
    const double s_plus = 0.5 * gap * std::sqrt(rs / v);
    return f0 / (1.0 + 2.1 * s_plus + 10.0 * s_plus * s_plus);
  }
};

TEST(CapillaryWillett, ForceGapCurveAndRuptureMatchClosedForm) {
  for (const double theta : {0.0, 0.0698, 0.5}) {
    WillettCapillary law;
    law.surface_tension = 0.021;
    law.contact_angle = theta;
    const WillettReference ref{0.021, theta};
    for (const Pair& p : pairs()) {
      for (const double vb : volumes(p)) {
        const double sc = ref.s_c(vb, p.ri, p.rj);
        expect_rel(law.rupture_distance(vb, p.ri, p.rj), sc, rel_tol, "Willett S_c");
        for (const double frac : {-0.01, 0.0, 1e-9, 0.05, 0.2, 0.5, 0.8, 0.999, 1.0 - 1e-12}) {
          const double gap = frac * sc;
          expect_rel(law.force(gap, p.ri, p.rj, vb), ref.force(gap, p.ri, p.rj, vb), rel_tol,
                     "Willett f_c(gap)");
        }
        const double sc_law = law.rupture_distance(vb, p.ri, p.rj); // same value to an ulp
        EXPECT_LT(law.force(sc_law, p.ri, p.rj, vb), 0.0);
        EXPECT_EQ(law.force(std::nextafter(sc_law, 1.0), p.ri, p.rj, vb), 0.0);
        EXPECT_EQ(law.force(3.0 * sc, p.ri, p.rj, vb), 0.0);
        // |dF/dS| at contact: 2.1/2 |F0| sqrt(R*/V).
        const double rs = WillettReference::r_star(p.ri, p.rj);
        expect_rel(law.stiffness(p.ri, p.rj, vb),
                   1.05 * std::abs(ref.force(0.0, p.ri, p.rj, vb)) * std::sqrt(rs / vb), rel_tol,
                   "Willett stiffness");
      }
    }
  }
}

TEST(CapillaryModel, VariantRuptureDistanceDispatchesToTheChosenLaw) {
  const double vb = 4e-17, ri = 5e-6, rj = 10e-6;
  CapillaryModel richefeu = RichefeuCapillary{0.072, 0.0698, 0.9};
  CapillaryModel willett = WillettCapillary{0.072, 0.0698};
  expect_rel(rupture_distance(richefeu, vb, ri, rj), RichefeuReference{0.072, 0.0698}.d_rupt(vb),
             rel_tol, "variant");
  expect_rel(rupture_distance(willett, vb, ri, rj), WillettReference{0.072, 0.0698}.s_c(vb, ri, rj),
             rel_tol, "variant");
}

// ---- Lubrication, docs/study.md §3
// ---------------------------------------------------------------
TEST(Lubrication, CoefficientIsThreeHalvesPiRSquaredEtaOverGapPlusAsperity) {
  for (const double eta : {1e-3, 1e-2, 6e-2, 1e-1}) {
    NormalLubrication lub;
    lub.viscosity = eta;
    lub.asperity = 5e-9; // 5e-4 d_min for d_min = 10 um
    for (const Pair& p : pairs()) {
      const double R2 = p.ri * p.rj; // R^2 with R = sqrt(R_i R_j)
      for (const double gap : {1e-10, 5e-9, 1e-7, 2e-6}) {
        expect_rel(lub.coefficient(gap, p.ri, p.rj), 1.5 * pi_ * R2 * eta / (gap + 5e-9), rel_tol,
                   "c(gap)");
      }
      // In contact (gap <= 0) the coefficient is 3/2 pi R^2 eta / delta_n0, whatever the overlap.
      for (const double gap : {0.0, -1e-12, -1e-8}) {
        expect_rel(lub.coefficient(gap, p.ri, p.rj), 1.5 * pi_ * R2 * eta / 5e-9, rel_tol,
                   "c in contact");
      }
    }
  }
  // Hand-worked: two 10 um spheres in contact in water, 1.5 pi (5e-6)^2 1e-3 / 5e-9 = 2.3562e-5 N
  // s/m, about half of gamma_n = 5e-5 (docs/study.md §4).
  NormalLubrication water;
  EXPECT_NEAR(water.coefficient(0.0, 5e-6, 5e-6), 2.35619449e-5, 1e-13);
}

} // namespace
} // namespace granudrum
