// Sphere-facet contact (docs/study.md §2 and 5): the overlap and the normal of a facet contact are
// those of the exact distance from the sphere's centre to the facet's face, edge or corner; a
// sphere over a feature shared by several facets of a wall feels one contact; a moving wall drags a
// sphere to its own speed with the wall's velocity at the contact point; a sphere carried by a
// turning drum slips where the drum's slope reaches the friction angle.
#include "granudrum/sim/simulation.hpp"
#include "granudrum/walls/drum_mesh.hpp"
#include "support/analytic.hpp"
#include "support/dem_scenes.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <vector>

namespace granudrum {
namespace {

using testing::make_wall;
using testing::sphere_mass;
using testing::square_y;

constexpr double kn = 100.0; // N/m, the study's k_n
constexpr double R = 1e-3;   // m, sphere radius of the static tests
constexpr double L = 5e-3;   // m, half side of the squares

struct Load {
  Vec3 force;
  Vec3 torque;
  std::size_t contacts;
};

// The force and torque on one sphere of radius R at `x`, without gravity, from the walls.
Load wall_load(std::vector<FacetMesh> meshes, const Vec3& x, RigidRotation motion = {}) {
  ParticleStore p;
  p.add(x, R, 3500.0);
  SimulationParameters sp;
  sp.gravity = {};
  sp.dt = 1e-6;
  sp.skin = 0.1 * R;
  sp.wall.normal.k_n = kn;
  Simulation sim(std::move(p), sp);
  for (FacetMesh& m : meshes)
    sim.add_wall(make_wall(std::move(m), "wall", motion));
  sim.prepare();
  return {sim.particles().force()[0], sim.particles().torque()[0], sim.wall_contacts()};
}

Load wall_load(FacetMesh mesh, const Vec3& x, RigidRotation motion = {}) {
  std::vector<FacetMesh> meshes;
  meshes.push_back(std::move(mesh));
  return wall_load(std::move(meshes), x, motion);
}

// k_n (R - d) n for the analytic closest point `c` of the wall to the centre x (d = |x - c|).
Vec3 expected_force(const Vec3& x, const Vec3& c) {
  const double d = norm(x - c);
  return (x - c) / d * (kn * (R - d));
}

// Force comparisons: the engine evaluates the same closed form in double precision, so the
// only error is round-off on the distance (|x| ~ 5 mm, R ~ 1 mm): 1e-9 of k_n R is ample and
// still far below any modelling error (a wrong feature or normal is off by > 1e-2 k_n R).
void expect_force(const Vec3& got, const Vec3& want) {
  const double tol = 1e-9 * kn * R;
  EXPECT_NEAR(got.x, want.x, tol);
  EXPECT_NEAR(got.y, want.y, tol);
  EXPECT_NEAR(got.z, want.z, tol);
}

FacetMesh one_square() {
  FacetMesh m;
  m.add_polygon(square_y(-L, L, -L, L));
  return m;
}

TEST(WallContact, FaceEdgeAndCornerMatchTheExactDistance) {
  struct Case {
    const char* what;
    Vec3 x;       // sphere centre
    Vec3 closest; // analytic closest point of the square [-L, L]^2 at y = 0
  };
  const std::array<Case, 6> cases{{
      {"face, above", {0.3 * L, 0.9 * R, -0.2 * L}, {0.3 * L, 0.0, -0.2 * L}},
      {"face, below (a lone facet is two-sided)",
       {0.1 * L, -0.8 * R, 0.4 * L},
       {0.1 * L, 0.0, 0.4 * L}},
      {"edge x = L", {L + 0.3 * R, 0.5 * R, 0.2 * L}, {L, 0.0, 0.2 * L}},
      {"edge z = -L, from below", {-0.6 * L, -0.45 * R, -L - 0.35 * R}, {-0.6 * L, 0.0, -L}},
      {"corner (L, 0, -L)", {L + 0.3 * R, 0.4 * R, -L - 0.2 * R}, {L, 0.0, -L}},
      {"corner (-L, 0, L)", {-L - 0.5 * R, 0.1 * R, L + 0.6 * R}, {-L, 0.0, L}},
  }};
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    const Load got = wall_load(one_square(), c.x);
    EXPECT_EQ(got.contacts, 1u);
    expect_force(got.force, expected_force(c.x, c.closest));
    // No tangential spring at the first evaluation, so the contact exerts no torque.
    EXPECT_LT(norm(got.torque), 1e-12 * kn * R * R);
  }
}

TEST(WallContact, NoForceBeyondContact) {
  // Within the neighbour skin of the edge (so the facet is in the particle's wall list) but
  // 6 % of R beyond contact: d = R sqrt(0.8^2 + 0.7^2) = 1.063 R.
  const Load got = wall_load(one_square(), {L + 0.8 * R, 0.7 * R, 0.0});
  EXPECT_EQ(got.contacts, 0u);
  EXPECT_EQ(norm(got.force), 0.0);
}

TEST(WallContact, TurnedWallUsesTheBodyFrameDistance) {
  // The same corner contact with the wall turned by 0.7 rad about a z axis through (1, 2, 0) mm:
  // the force is the body-frame answer turned the same way.
  const Vec3 axis_point{1e-3, 2e-3, 0.0};
  RigidRotation motion(axis_point, {0.0, 0.0, 1.0}, 0.0);
  const double a = 0.7;
  motion.set_angle(a);
  const auto turn = [a](const Vec3& v) {
    return Vec3{v.x * std::cos(a) - v.y * std::sin(a), v.x * std::sin(a) + v.y * std::cos(a), v.z};
  };
  const Vec3 body{L + 0.3 * R, 0.4 * R, -L - 0.2 * R};
  const Vec3 x = axis_point + turn(body - axis_point);
  const Load got = wall_load(one_square(), x, motion);
  EXPECT_EQ(got.contacts, 1u);
  expect_force(got.force, turn(expected_force(body, {L, 0.0, -L})));
}

TEST(WallContact, SharedEdgeOfCoplanarFacetsCountsOnce) {
  // Two coplanar squares meeting along x = 0: a sphere over the seam, at any offset, overlaps
  // the plane once, so it must feel k_n (R - h) along +y exactly as over a single square.
  FacetMesh m;
  m.add_polygon(square_y(-L, 0.0, -L, L));
  m.add_polygon(square_y(0.0, L, -L, L));
  for (double x : {0.3 * R, -0.3 * R, 1e-9 * R, -1e-9 * R, 0.0}) {
    SCOPED_TRACE(::testing::Message() << "offset from the seam x = " << x);
    const Vec3 centre{x, 0.9 * R, 0.1 * L};
    const Load got = wall_load(m, centre);
    EXPECT_EQ(got.contacts, 1u);
    expect_force(got.force, expected_force(centre, {x, 0.0, 0.1 * L}));
  }
}

TEST(WallContact, SharedCornerOfFourCoplanarFacetsCountsOnce) {
  FacetMesh m;
  m.add_polygon(square_y(-L, 0.0, -L, 0.0));
  m.add_polygon(square_y(0.0, L, -L, 0.0));
  m.add_polygon(square_y(-L, 0.0, 0.0, L));
  m.add_polygon(square_y(0.0, L, 0.0, L));
  for (const Vec3& centre :
       {Vec3{0.2 * R, 0.9 * R, -0.3 * R}, Vec3{0.0, 0.9 * R, 0.4 * R}, Vec3{0.0, 0.9 * R, 0.0}}) {
    SCOPED_TRACE(::testing::Message()
                 << "centre (" << centre.x << ", " << centre.y << ", " << centre.z << ")");
    const Load got = wall_load(m, centre);
    EXPECT_EQ(got.contacts, 1u);
    expect_force(got.force, expected_force(centre, {centre.x, 0.0, centre.z}));
  }
}

TEST(WallContact, DiagonalOfATriangulatedSquareCountsOnce) {
  // The same square as two triangles (as an STL file gives it), sphere over the diagonal x = z.
  FacetMesh m;
  const std::array<Vec3, 3> t1{Vec3{-L, 0.0, -L}, Vec3{-L, 0.0, L}, Vec3{L, 0.0, L}};
  const std::array<Vec3, 3> t2{Vec3{-L, 0.0, -L}, Vec3{L, 0.0, L}, Vec3{L, 0.0, -L}};
  m.add_polygon(t1);
  m.add_polygon(t2);
  for (double t : {0.1 * L, -0.37 * L, 0.0}) {
    SCOPED_TRACE(::testing::Message() << "centre over the diagonal at x = z = " << t);
    const Vec3 centre{t, 0.9 * R, t};
    const Load got = wall_load(m, centre);
    EXPECT_EQ(got.contacts, 1u);
    expect_force(got.force, expected_force(centre, {t, 0.0, t}));
  }
}

TEST(WallContact, CentreOfAFanTriangulatedCapCountsOnce) {
  // A flat disc as an STL exporter writes an end cap: 12 triangles fanning out from the centre.
  // A sphere resting on the cap's centre, or beside it, overlaps the plane once: one contact
  // with k_n (R - h) along +y. (The triangles that share only the centre vertex with the one
  // under the sphere have their closest points on their own radial edges, which lie inside the
  // sphere but are no separate contact: the surface is one plane there.)
  FacetMesh m;
  const int n = 12;
  for (int k = 0; k < n; ++k) {
    const double a0 = 2.0 * pi * k / n, a1 = 2.0 * pi * (k + 1) / n;
    // Counter-clockwise seen from +y: (x, z) = (cos, -sin) turns positively about +y.
    const std::array<Vec3, 3> t{Vec3{0.0, 0.0, 0.0}, Vec3{L * std::cos(a0), 0.0, -L * std::sin(a0)},
                                Vec3{L * std::cos(a1), 0.0, -L * std::sin(a1)}};
    m.add_polygon(t);
    ASSERT_GT(m.normal(static_cast<std::size_t>(k)).y, 0.0);
  }
  for (const Vec3& centre : {Vec3{0.0, 0.9 * R, 0.0}, Vec3{0.3 * R, 0.9 * R, 0.1 * R}}) {
    SCOPED_TRACE(::testing::Message()
                 << "centre (" << centre.x << ", " << centre.y << ", " << centre.z << ")");
    const Load got = wall_load(m, centre);
    EXPECT_EQ(got.contacts, 1u);
    expect_force(got.force, expected_force(centre, {centre.x, 0.0, centre.z}));
  }
}

TEST(WallContact, SphereRestingNearAVertexOfATriangulatedFloorFeelsOneContact) {
  // A flat floor as an STL file gives it: squares of side 2 R, each split along the same
  // diagonal, so that six triangles meet at every inner vertex. A sphere resting with the
  // study's tiny relative overlap (1e-3 R; the overlap disc on the plane has radius
  // sqrt(2 R 1e-3 R) = 0.045 R) with its foot 0.02 R from the vertex at the origin, in any
  // direction, overlaps the plane once: one contact, k_n 1e-3 R along +y.
  FacetMesh m;
  const double h = 2.0 * R;
  for (int i = -2; i < 2; ++i) {
    for (int j = -2; j < 2; ++j) {
      const double x0 = i * h, x1 = x0 + h, z0 = j * h, z1 = z0 + h;
      const std::array<Vec3, 3> lower{Vec3{x0, 0.0, z0}, Vec3{x1, 0.0, z1}, Vec3{x1, 0.0, z0}};
      const std::array<Vec3, 3> upper{Vec3{x0, 0.0, z0}, Vec3{x0, 0.0, z1}, Vec3{x1, 0.0, z1}};
      m.add_polygon(lower);
      m.add_polygon(upper);
    }
  }
  for (std::size_t f = 0; f < m.size(); ++f)
    ASSERT_GT(m.normal(f).y, 0.0);
  for (int k = 0; k < 12; ++k) {
    const double a = 2.0 * pi * (k + 0.25) / 12.0;
    const Vec3 centre{0.02 * R * std::cos(a), R - 1e-3 * R, 0.02 * R * std::sin(a)};
    SCOPED_TRACE(::testing::Message() << "foot at angle " << a * 180.0 / pi << " degrees");
    const Load got = wall_load(m, centre);
    EXPECT_EQ(got.contacts, 1u);
    expect_force(got.force, expected_force(centre, {centre.x, 0.0, centre.z}));
  }
}

TEST(WallContact, ConvexRidgeIsOneEdgeContactOrTheNearerFace) {
  // A roof: facets A (x >= 0) and B (x <= 0) sloping down by 20 degrees from the ridge x = y = 0.
  const double phi = 20.0 * pi / 180.0;
  const double c = std::cos(phi), s = std::sin(phi);
  FacetMesh m;
  const std::array<Vec3, 4> a{Vec3{0.0, 0.0, -L}, Vec3{0.0, 0.0, L}, Vec3{L * c, -L * s, L},
                              Vec3{L * c, -L * s, -L}};
  const std::array<Vec3, 4> b{Vec3{0.0, 0.0, -L}, Vec3{-L * c, -L * s, -L}, Vec3{-L * c, -L * s, L},
                              Vec3{0.0, 0.0, L}};
  m.add_polygon(a);
  m.add_polygon(b);
  ASSERT_GT(m.normal(0).y, 0.0);
  ASSERT_GT(m.normal(1).y, 0.0);
  {
    // Centre outside both faces' regions: both facets report the ridge point, one contact.
    const Vec3 centre{0.2 * R, 0.9 * R, 0.1 * L};
    const Load got = wall_load(m, centre);
    EXPECT_EQ(got.contacts, 1u);
    expect_force(got.force, expected_force(centre, {0.0, 0.0, 0.1 * L}));
  }
  {
    // Centre over face A: A's face contact (d = 0.5 R (sin + cos)) is the contact; B's closest
    // point, the ridge, is farther and part of the same surface.
    const Vec3 centre{0.5 * R, 0.5 * R, -0.2 * L};
    const Vec3 na{s, c, 0.0};
    const Vec3 foot = centre - na * dot(centre, na);
    ASSERT_GT(foot.x, 0.0);
    const Load got = wall_load(m, centre);
    EXPECT_EQ(got.contacts, 1u);
    expect_force(got.force, expected_force(centre, foot));
  }
}

TEST(WallContact, ConcaveCornerGivesBothFaceContacts) {
  // A floor (y = 0) and a wall (x = 0, normal +x) of one mesh: a sphere in the corner touches
  // both faces, as it touches the drum's cylinder and end cap.
  FacetMesh m;
  m.add_polygon(square_y(0.0, L, -L, L));
  const std::array<Vec3, 4> side{Vec3{0.0, 0.0, -L}, Vec3{0.0, L, -L}, Vec3{0.0, L, L},
                                 Vec3{0.0, 0.0, L}};
  m.add_polygon(side);
  ASSERT_GT(m.normal(1).x, 0.0);
  const Vec3 centre{0.8 * R, 0.9 * R, 0.0};
  const Load got = wall_load(m, centre);
  EXPECT_EQ(got.contacts, 2u);
  expect_force(got.force, expected_force(centre, {centre.x, 0.0, 0.0}) +
                              expected_force(centre, {0.0, centre.y, 0.0}));
}

TEST(WallContact, EdgeOfAnotherFacetNextToAFaceContactIsFelt) {
  // A sphere standing on a floor against a low step (a lifter of height 0.5 R < R, as an STL
  // drum may hold): it touches the floor's face and, separately, the step's top edge, which is
  // no part of the floor. Both are contacts: the force is the sum of the two analytic ones.
  const double xs = 2e-3, hs = 0.5 * R;
  FacetMesh m;
  m.add_polygon(square_y(-L, L, -L, L));
  // The step's riser (plane x = xs, normal -x, facing the sphere) and its top (y = hs, +y).
  const std::array<Vec3, 4> riser{Vec3{xs, 0.0, -L}, Vec3{xs, 0.0, L}, Vec3{xs, hs, L},
                                  Vec3{xs, hs, -L}};
  m.add_polygon(riser);
  m.add_polygon(square_y(xs, L, -L, L, hs));
  ASSERT_LT(m.normal(1).x, 0.0);
  const Vec3 centre{xs - 0.7 * R, 0.95 * R, 0.0};
  const Vec3 floor_point{centre.x, 0.0, 0.0};
  const Vec3 edge_point{xs, hs, 0.0}; // d = R sqrt(0.49 + 0.2025) = 0.832 R
  const Load got = wall_load(m, centre);
  EXPECT_EQ(got.contacts, 2u);
  expect_force(got.force, expected_force(centre, floor_point) + expected_force(centre, edge_point));
  // Without the floor the step alone gives exactly the edge contact (the two step facets share
  // the edge and count it once).
  FacetMesh step;
  step.add_polygon(riser);
  step.add_polygon(square_y(xs, L, -L, L, hs));
  const Load alone = wall_load(step, centre);
  EXPECT_EQ(alone.contacts, 1u);
  expect_force(alone.force, expected_force(centre, edge_point));
}

TEST(WallContact, FacetsOfDifferentWallsAreSeparateContacts) {
  // The same floor + step as two walls: two contacts, whatever the features.
  const double xs = 2e-3, hs = 0.5 * R;
  FacetMesh floor;
  floor.add_polygon(square_y(-L, L, -L, L));
  FacetMesh step;
  const std::array<Vec3, 4> riser{Vec3{xs, 0.0, -L}, Vec3{xs, 0.0, L}, Vec3{xs, hs, L},
                                  Vec3{xs, hs, -L}};
  step.add_polygon(riser);
  std::vector<FacetMesh> meshes;
  meshes.push_back(std::move(floor));
  meshes.push_back(std::move(step));
  const Vec3 centre{xs - 0.7 * R, 0.95 * R, 0.0};
  const Load got = wall_load(std::move(meshes), centre);
  EXPECT_EQ(got.contacts, 2u);
  expect_force(got.force, expected_force(centre, {centre.x, 0.0, 0.0}) +
                              expected_force(centre, {xs, hs, 0.0}));
}

// ---- moving walls ----------------------------------------------------------------------------

// The study's contact law on a 100 um sphere: omega_n dt = 0.023, damping ratio 0.06 (normal)
// and 0.12 (tangential), so the contact is well resolved and rings down in under 0.1 ms.
constexpr double rs = 50e-6, rho = 3500.0, g = 9.81, mu = 0.5;

SimulationParameters moving_wall_parameters(double dt) {
  SimulationParameters sp;
  sp.dt = dt;
  sp.gravity = {0.0, -g, 0.0};
  sp.wall.tangential.mu = mu;
  sp.skin = 0.02 * rs;
  return sp;
}

struct Drag {
  double speed_mid;   // sphere speed (along x) half way through the slip phase
  Vec3 velocity_end;  // sphere velocity at the end
  Vec3 spin_end;      // angular velocity at the end
  Vec3 wall_velocity; // wall velocity at the contact point at the end
  double slip_end;    // |velocity of the sphere's contact point - wall velocity| at the end
};

// A sphere at rest on a square that turns in its own plane about the y axis through
// (0, 0, -Z): under the sphere the floor moves along +x at V = omega Z.
Drag drag_on_moving_floor(bool locked_rotation, double V, double t_mid, double t_end) {
  const double Z = 1.0, omega = V / Z, dt = 1e-7;
  const double m = sphere_mass(rs, rho);
  ParticleStore p;
  p.add({0.0, rs - m * g / kn, 0.0}, rs, rho); // at its equilibrium overlap
  if (locked_rotation)
    p.inv_inertia()[0] = 0.0;
  Simulation sim(std::move(p), moving_wall_parameters(dt));
  FacetMesh floor;
  floor.add_polygon(square_y(-2e-3, 2e-3, -2e-3, 2e-3));
  sim.add_wall(
      make_wall(std::move(floor), "belt", RigidRotation({0.0, 0.0, -Z}, {0.0, 1.0, 0.0}, omega)));
  const auto n_mid = static_cast<std::uint64_t>(std::llround(t_mid / dt));
  const auto n_end = static_cast<std::uint64_t>(std::llround(t_end / dt));
  sim.run(n_mid);
  Drag out{};
  out.speed_mid = sim.particles().velocity()[0].x;
  sim.run(n_end - n_mid);
  const Vec3 x = sim.particles().position()[0];
  out.velocity_end = sim.particles().velocity()[0];
  out.spin_end = sim.particles().angular_velocity()[0];
  const Vec3 contact{x.x, 0.0, x.z};
  out.wall_velocity = sim.walls()[0].motion.velocity_at(contact);
  out.slip_end = norm(out.velocity_end + cross(out.spin_end, contact - x) - out.wall_velocity);
  return out;
}

TEST(MovingWall, LockedSphereIsDraggedToTheWallSpeed) {
  // Kinetic friction accelerates the sphere at mu g until it moves with the floor (t = V / mu g
  // = 2 ms); from then on it rides with the wall material under it.
  const double V = 0.01, t_slip = V / (mu * g);
  const Drag d = drag_on_moving_floor(true, V, 0.5 * t_slip, 2.5 * t_slip);
  EXPECT_NEAR(d.speed_mid, mu * g * 0.5 * t_slip, 0.01 * 0.5 * V); // 1 %: kinetic friction mu g
  // The wall's speed, read from the wall's own velocity field at the contact point. 1e-3 V
  // covers the residual tangential ringing and the 1e-5 rad the belt has turned.
  EXPECT_NEAR(d.velocity_end.x, d.wall_velocity.x, 1e-3 * V);
  EXPECT_NEAR(d.velocity_end.z, d.wall_velocity.z, 1e-3 * V);
  EXPECT_NEAR(d.wall_velocity.x, V, 1e-4 * V);
  EXPECT_LT(d.slip_end, 1e-3 * V);
}

TEST(MovingWall, FreeSphereEndsRollingAtTwoSeventhsOfTheWallSpeed) {
  // In the floor's frame the sphere starts sliding at -V without spin and ends rolling at
  // 5/7 of that (angular momentum about the contact point is conserved): in the world frame
  // it moves at V - 5/7 V = 2/7 V, after t = 2 V / (7 mu g).
  const double V = 0.01, t_slip = 2.0 * V / (7.0 * mu * g);
  const Drag d = drag_on_moving_floor(false, V, 0.5 * t_slip, 4.0 * t_slip);
  EXPECT_NEAR(d.speed_mid, mu * g * 0.5 * t_slip, 0.01 * mu * g * 0.5 * t_slip);
  EXPECT_NEAR(d.velocity_end.x, 2.0 / 7.0 * V, 0.01 * 2.0 / 7.0 * V); // 1 %
  // Rolling on the floor: the contact point moves with the wall material.
  EXPECT_LT(d.slip_end, 1e-3 * V);
}

TEST(Drum, LockedSphereSlipsWhereTheFacetSlopeReachesTheFrictionAngle) {
  // A sphere carried by a turning drum (24 facets, 2 mm across, omega = 10 rad/s), with its
  // rotation locked at the drum's rate so that it can ride rigidly with the facet, sticks
  // until the static friction needed, m g sin(a), reaches mu times the normal force
  // m g cos(a) + m omega^2 r (weight plus centrifugal load, r = distance of its centre from the
  // axis): sin(a) = mu (cos(a) + omega^2 r / g). The slip is read off the facet contact's
  // force, whose tangential part saturates at mu f_n there.
  const double D = 2e-3, length = 1e-3, omega = 10.0, dt = 5e-7;
  const int n = 24;
  const double m = sphere_mass(rs, rho);
  const double r_in = drum_inscribed_radius(D, n);
  // Facet 18 spans 270 to 285 degrees; turned by -7.5 degrees its middle is at the bottom.
  const std::uint32_t facet = 18;
  RigidRotation motion({0.0, 0.0, 0.0}, {0.0, 0.0, 1.0}, omega);
  motion.set_angle(-7.5 * pi / 180.0);
  const double r_c = r_in - rs + m * (g + omega * omega * r_in) / kn; // centre at equilibrium
  ParticleStore p;
  p.add({0.0, -r_c, 0.5 * length}, rs, rho);
  p.velocity()[0] = {omega * r_c, 0.0, 0.0}; // riding with the drum
  p.angular_velocity()[0] = {0.0, 0.0, omega};
  p.inv_inertia()[0] = 0.0;
  SimulationParameters sp = moving_wall_parameters(dt);
  Simulation sim(std::move(p), sp);
  const std::size_t w = sim.add_wall(make_wall(make_drum_mesh(D, length, n), "drum", motion));
  sim.prepare();
  ASSERT_NEAR(sim.walls()[w].motion.direction_to_world(sim.walls()[w].mesh.normal(facet)).y, 1.0,
              1e-12);

  const double ratio = omega * omega * r_c / g;
  const double a_slip =
      testing::bisect([&](double a) { return std::sin(a) - mu * (std::cos(a) + ratio); }, 0.0, 1.0);
  double a_found = -1.0;
  for (int s = 0; s < 400'000 && a_found < 0.0; ++s) {
    sim.step();
    const auto slot = testing::wall_slot(sim, 0, static_cast<std::uint32_t>(w), facet);
    ASSERT_TRUE(slot.has_value());
    const ContactState& h = sim.wall_history()[*slot];
    ASSERT_TRUE(h.touching());
    const Wall& wall = sim.walls()[w];
    // Slip: the contact force the step applied reaches the Coulomb cap, |f_t| = mu f_n.
    const Vec3 normal = wall.motion.direction_to_world(wall.mesh.normal(facet));
    const Vec3 force = sim.wall_sweep(*slot).contact_force;
    const double fn = dot(force, normal);
    const double ft = norm(force - normal * fn);
    if (fn > 0.0 && ft >= 0.999 * mu * fn) {
      a_found = std::acos(wall.motion.direction_to_world(wall.mesh.normal(facet)).y);
    }
  }
  ASSERT_GT(a_found, 0.0) << "the sphere never slipped";
  // 0.1 degree: the spring follows the quasi-static load to O(omega / omega_t) ~ 1e-4 and the
  // 0.999 threshold shifts the angle by ~0.02 degree; a sphere that slid from the start, or
  // stuck to 45 degrees, would be off by tens of degrees.
  EXPECT_NEAR(a_found * 180.0 / pi, a_slip * 180.0 / pi, 0.1);
  RecordProperty("slip_angle_deg", std::to_string(a_found * 180.0 / pi));
}

} // namespace
} // namespace granudrum
