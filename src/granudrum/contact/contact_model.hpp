// The contact model of a run, written once (STYLE 1-4): one composition of the force laws of
// docs/study.md §2 and 3 (normal spring, dashpots, tangential spring with Coulomb cap, capillary
// bridge, lubrication) and rolling resistance, chosen once per run from a table and used by
// particle pairs and facets alike (a facet is the infinite-mass partner). The pair and wall loops
// of Simulation own the geometry and the accumulation; what a contact does with them is here
// (docs/models.md).
#pragma once

#include "granudrum/contact/contact_state.hpp"
#include "granudrum/contact/pair_geometry.hpp"
#include "granudrum/integrate/dissipative_step.hpp"
#include "granudrum/liquid/liquid_model.hpp"
#include "granudrum/models/absent_parts.hpp"
#include "granudrum/models/concepts.hpp"
#include "granudrum/models/linear_dashpot.hpp"
#include "granudrum/models/linear_normal.hpp"
#include "granudrum/models/linear_tangential.hpp"
#include "granudrum/models/rolling_resistance.hpp"

#include <cstdint>
#include <variant>

namespace granudrum {

/// The dry contact law of one kind of contact (particle-particle or particle-wall) as a run
/// configures it: linear spring-dashpot normal, tangential spring-dashpot with Coulomb cap,
/// rolling resistance.
struct ContactLaw {
  LinearNormal normal{};
  LinearTangential tangential{};
  double gamma_n = 5e-5; ///< N s/m, normal dashpot
  double gamma_t = 5e-5; ///< N s/m, tangential dashpot
  /// mu_r of the rolling resistance (models/rolling_resistance.hpp); 0 = none (the study).
  double rolling_friction = 0.0;
};

/// What a bridge did at this force evaluation.
enum class BridgeEvent : std::uint8_t { none, formed, ruptured };

template <NormalElasticLaw Normal, DampingLaw Damping, TangentialLaw Tangential,
          CapillaryForceLaw Capillary, LubricationLaw Lubrication, RollingLaw Rolling = NoRolling>
struct ContactModel {
  Normal normal{};
  Damping damping{};
  Tangential tangential{};
  Capillary capillary{};
  Lubrication lubrication{};
  Rolling rolling{};
  /// Whether the Coulomb cap sees f_n + |f_c| instead of f_n (liquid option; off in the study).
  bool coulomb_includes_capillary = false;

  /// Whether two wet particles of this model hold bridges (false: a dry run, or a wall).
  static constexpr bool forms_bridges = Capillary::forms_bridges;
  /// Whether contacts of this model resist rolling (false: the rolling part is compiled away).
  static constexpr bool resists_rolling = Rolling::acts;

  /// The bridge of a wet pair (docs/study.md §3): it forms when the pair touches and breaks beyond
  /// the rupture distance. Unless it broke, gives its capillary force f_c (N, < 0 pulls) and
  /// lubrication coefficient (N s/m) at the pair's gap.
  BridgeEvent bridge(const PairGeometry& g, bool touching, ContactState& h, double spring_dt,
                     double& capillary_force, double& lubrication_coefficient) const {
    BridgeEvent event = BridgeEvent::none;
    if (touching && !h.bridged()) {
      h.flags |= ContactState::has_bridge;
      h.bridge_age = 0.0;
      event = BridgeEvent::formed;
    } else if (!touching &&
               g.gap > capillary.rupture_distance(h.bridge_volume, g.radius_i, g.radius_j)) {
      h.flags &= static_cast<std::uint8_t>(~ContactState::has_bridge);
      h.bridge_volume = 0.0;
      return BridgeEvent::ruptured;
    }
    h.bridge_age += spring_dt;
    // In contact the force does not depend on V_b, so a bridge formed this step needs none.
    capillary_force = capillary.force(g.gap, g.radius_i, g.radius_j, h.bridge_volume);
    lubrication_coefficient = lubrication.coefficient(g.gap, g.radius_i, g.radius_j);
    return event;
  }

  /// What a touching contact adds to the forces on i (opposite on j): the normal force
  /// f_n^e + f_c along n (N) and, in the explicit scheme only, the capped tangential spring
  /// force (N; the implicit scheme applies it in the dissipative step).
  struct Forces {
    double normal = 0.0;
    Vec3 tangential{};
  };

  /// A touching contact (overlap > 0, branches and contact velocity set in `g`): marks the
  /// history (h, sweep) in contact, advances its tangential spring by spring_dt (s), turns its
  /// rolling torque into the tangent plane and fills the dissipative step's pair `p` with what
  /// the sweep needs (a wall contact's caller sets the wall's velocity and angular velocity).
  /// `capillary_force` f_c (N) of its bridge, 0 without.
  Forces touch(const PairGeometry& g, ContactState& h, ContactSweepState& sweep,
               double capillary_force, double spring_dt, DissipationScheme scheme,
               DissipativePair& p) const {
    h.flags |= ContactState::in_contact;
    const double fn = normal.force(-g.gap); // f_n^e = k_n overlap
    const double coulomb_extra = coulomb_includes_capillary ? -capillary_force : 0.0;
    Forces out;
    out.normal = fn + capillary_force; // (f_n + f_c) n_ij; f_t t_ij below or in the sweep
    if (scheme == DissipationScheme::Implicit) {
      tangential.grow(g, h.tangential_spring, spring_dt);
      p.k_t = tangential.stiffness();
    } else {
      out.tangential =
          tangential.spring_force(g, h.tangential_spring, fn + coulomb_extra, spring_dt);
      p.spring_force = out.tangential;
    }
    p.branch_i = g.branch_i;
    p.branch_j = g.branch_j;
    p.history = &h;
    p.sweep = &sweep;
    p.elastic_normal = fn;
    p.k_n = normal.stiffness();
    p.overlap = -g.gap;
    p.coulomb_extra = coulomb_extra;
    p.gamma_n = damping.normal_coefficient();
    p.gamma_t = damping.tangential_coefficient();
    p.mu = tangential.friction();
    if constexpr (Rolling::acts) {
      const double r_r = rolling_radius(g.radius_i, g.radius_j, g.is_wall);
      rolling.turn(g, sweep.rolling_torque);
      p.k_r = rolling.stiffness(r_r);
      p.rolling_arm = rolling.cap_arm(r_r);
    }
    return out;
  }

  /// Energy stored in the springs of a contact (J): the normal spring at `overlap` (m, counted
  /// only when positive) and the tangential spring of its history.
  double normal_energy(double overlap) const {
    return overlap > 0.0 ? normal.energy(overlap) : 0.0;
  }
  double tangential_energy(const ContactState& h) const {
    return tangential.energy(h.tangential_spring);
  }
  /// Energy of the rolling spring of a contact (J) between spheres of radii r_i and r_j (m;
  /// r_j unused on a wall).
  double rolling_energy(const ContactSweepState& sweep, double r_i, double r_j, bool wall) const {
    return rolling.energy(sweep.rolling_torque, rolling_radius(r_i, r_j, wall));
  }
};

/// The dry part of every model, built from a configured law (the rolling law, where the model
/// has one, takes mu_r and follows the tangential stiffness).
template <class Model>
Model dry_contact_model(const ContactLaw& law) {
  Model m;
  m.normal = law.normal;
  m.damping = LinearDashpot{law.gamma_n, law.gamma_t};
  m.tangential = law.tangential;
  if constexpr (Model::resists_rolling)
    m.rolling = EpsdRolling{law.rolling_friction, law.tangential.k_t};
  return m;
}

template <CapillaryForceLaw Capillary, LubricationLaw Lubrication, RollingLaw Rolling = NoRolling>
using LinearContactModel =
    ContactModel<LinearNormal, LinearDashpot, LinearTangential, Capillary, Lubrication, Rolling>;

/// A contact with a wall, and a pair of a dry run: no bridge.
using DryContactModel = LinearContactModel<NoCapillary, NoLubrication>;
/// The same with rolling resistance.
using DryRollingContactModel = LinearContactModel<NoCapillary, NoLubrication, EpsdRolling>;

/// The table from configuration to model of particle pairs (STYLE 4): one alternative per
/// combination of the parts that may be absent; std::visit picks the fully typed pair loop.
using PairContactModel =
    std::variant<DryContactModel, LinearContactModel<RichefeuCapillary, NoLubrication>,
                 LinearContactModel<RichefeuCapillary, NormalLubrication>,
                 LinearContactModel<WillettCapillary, NoLubrication>,
                 LinearContactModel<WillettCapillary, NormalLubrication>, DryRollingContactModel,
                 LinearContactModel<RichefeuCapillary, NoLubrication, EpsdRolling>,
                 LinearContactModel<RichefeuCapillary, NormalLubrication, EpsdRolling>,
                 LinearContactModel<WillettCapillary, NoLubrication, EpsdRolling>,
                 LinearContactModel<WillettCapillary, NormalLubrication, EpsdRolling>>;

/// The model of particle-wall contacts (no bridge), with or without rolling resistance.
using WallContactModel = std::variant<DryContactModel, DryRollingContactModel>;

namespace detail {
template <class Rolling>
PairContactModel make_pair_model_with(const ContactLaw& law, const LiquidParameters& liquid) {
  if (!liquid.enabled)
    return dry_contact_model<LinearContactModel<NoCapillary, NoLubrication, Rolling>>(law);
  const bool viscous = liquid.lubrication.viscosity > 0.0;
  return std::visit(
      [&](const auto& capillary) -> PairContactModel {
        using Capillary = std::decay_t<decltype(capillary)>;
        if (viscous) {
          auto m =
              dry_contact_model<LinearContactModel<Capillary, NormalLubrication, Rolling>>(law);
          m.capillary = capillary;
          m.lubrication = liquid.lubrication;
          m.coulomb_includes_capillary = liquid.coulomb_includes_capillary;
          return m;
        }
        auto m = dry_contact_model<LinearContactModel<Capillary, NoLubrication, Rolling>>(law);
        m.capillary = capillary;
        m.coulomb_includes_capillary = liquid.coulomb_includes_capillary;
        return m;
      },
      liquid.capillary);
}
} // namespace detail

/// The pair model of a run: dry unless the liquid is enabled; lubrication only where the
/// viscosity is positive; rolling resistance only where rolling_friction is positive.
inline PairContactModel make_pair_model(const ContactLaw& law, const LiquidParameters& liquid) {
  if (law.rolling_friction > 0.0)
    return detail::make_pair_model_with<EpsdRolling>(law, liquid);
  return detail::make_pair_model_with<NoRolling>(law, liquid);
}

/// The wall model of a run: rolling resistance only where the wall's rolling_friction is
/// positive.
inline WallContactModel make_wall_model(const ContactLaw& law) {
  if (law.rolling_friction > 0.0)
    return dry_contact_model<DryRollingContactModel>(law);
  return dry_contact_model<DryContactModel>(law);
}

} // namespace granudrum
