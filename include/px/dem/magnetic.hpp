#pragma once
/// \file Magnetic force models (physics.md §5): the external field of the [magnetic] sources,
/// the magnetophoretic force F = V chi_eff (B.grad)B / mu0 on every susceptible particle, and
/// the force between induced point dipoles m = V chi_eff B / mu0 within a cutoff. Built only
/// when the case has a [magnetic] section. A particle's moment follows from its radius, its
/// susceptibility and the field at its centre; per-particle fields only for held forces (mag_f)
/// and mutual induction (mag_m).
#include "px/config/case.hpp"
#include "px/dem/force_model.hpp"

#include <array>
#include <cmath>
#include <memory>
#include <numbers>
#include <vector>

namespace px::dem {

using Mat3 = Eigen::Matrix3d;

using config::kMu0;

/// The exact field of a circular current loop (axis z, centre c, radius a, n I ampere-turns) at
/// x [T]: the closed form in complete elliptic integrals (Simpson, Lane, Immer & Youngquist,
/// NASA/TM-2013-217919), on the axis its limit mu0 n I a^2 / (2 (a^2 + z^2)^{3/2}).
Vec3 loop_field(const Vec3& c, double a, double nI, const Vec3& x);
/// The exact field of a rectangular loop (axis z, centre c, sides sx along x and sy along y, n I
/// ampere-turns, counter-clockwise seen from +z) at x [T]: the closed form of its four straight
/// sides, each mu0 I / (4 pi) (r1 x r2)(|r1| + |r2|) / (|r1| |r2| (|r1| |r2| + r1.r2)).
Vec3 rectangle_field(const Vec3& c, double sx, double sy, double nI, const Vec3& x);

/// The sum of the case's field sources, scaled by the timeline's field factor f: B(x) = f B_s(x)
/// and (B.grad)B = f^2 [J_s B_s + K] with J_s = dB_s/dx and K the "force" sources' (B.grad)B.
/// Uniform, gradient and profile sources are analytic; coils are exact loop fields, with J by
/// central differences, cached on a grid over the domain unless coil_cache_spacing = 0.
class MagneticField {
public:
  /// `box` is the domain size (the coil cache covers [0, box]).
  explicit MagneticField(const config::Magnetic& m, const Vec3& box = Vec3::Zero());
  /// B [T] at x.
  Vec3 field(const Vec3& x, double f) const;
  /// (B.grad)B [T^2/m] at x.
  Vec3 b_grad_b(const Vec3& x, double f) const;
  /// B and J = dB/dx of the sources at factor 1.
  void field_and_gradient(const Vec3& x, Vec3& b, Mat3& g) const;
  /// Whether B(x) is parallel to one unit vector e at every x (no coils; the gradient, the
  /// profiles and the uniform part along one axis, or a uniform field alone), and e if so.
  bool common_direction(Vec3& e) const;

private:
  /// An axial profile as a cubic Hermite spline through the points (tangents: finite
  /// differences), so B_z and dB_z/dz are continuous; constant beyond the end points.
  struct Profile {
    std::vector<double> z, bz, slope;
    void eval(double zz, double& b, double& dbdz) const;
  };
  struct Coil {
    Vec3 centre;
    double radius, nI;
    bool rectangle = false;
    double sx = 0, sy = 0;
    int axis = 2; ///< the coil's frame: global axis (axis + 1 + k) % 3 is its axis k
    Vec3 field(const Vec3& x) const;
    double size() const { return rectangle ? 0.5 * std::min(sx, sy) : radius; }
  };
  /// B at x, and J = dB/dx into *g unless g is null (B alone reads a quarter of the cache).
  void sources(const Vec3& x, Vec3& b, Mat3* g) const;
  /// The coils' B and J, exact (J by central differences of step 1e-5 of the radius).
  void coils_exact(const Vec3& x, Vec3& b, Mat3& g) const;
  Vec3 b0_{0, 0, 0}, g_{0, 0, 0}, k_{0, 0, 0};
  std::vector<Profile> profiles_;
  std::vector<Coil> coils_;
  /// The coil cache: nodes lo + h (i, j, k), 12 values a node (B, then J row by row), filled
  /// at the first evaluation (a model list built only for its reach never fills it).
  void fill_cache() const;
  Vec3 lo_{0, 0, 0}, h_{0, 0, 0};
  std::array<int, 3> n_{0, 0, 0};
  bool cached_ = false;
  mutable std::vector<double> cache_;
};

/// V chi_eff / mu0 of particle i [m^3 A/(T m)]: its moment per field, m = coef B.
inline double magnetic_coefficient(double radius, double chi_eff) {
  return (4.0 / 3.0) * std::numbers::pi * radius * radius * radius * chi_eff / kMu0;
}

/// Each particle's effective susceptibility chi/(1 + chi/3): its type's, or drawn from the
/// type's susceptibility distribution by (run.seed, id) (no per-particle field: ghosts and
/// restarts draw the same value).
class Susceptibilities {
public:
  explicit Susceptibilities(const config::Case& c);
  double of(int type, std::int64_t id) const {
    const auto t = std::size_t(type);
    return dist_[t].kind == config::PropertyKind::Constant ? chi_[t] : drawn(t, id);
  }

private:
  double drawn(std::size_t type, std::int64_t id) const;
  std::vector<double> chi_, value_; ///< per type: the effective and the given susceptibility
  std::vector<config::PropertyDistribution> dist_;
  std::uint64_t seed_;
};

/// The field of case c's sources over its domain (one per run, shared by the models).
std::shared_ptr<const MagneticField> make_field(const config::Case& c);

/// The force of the external field on each owned susceptible particle.
class Magnetophoresis final : public ForceModel {
public:
  Magnetophoresis(const config::Case& c, std::shared_ptr<const MagneticField> field);
  const char* name() const override { return "magnetophoresis"; }
  Phase phase() const override { return Phase::Magnetic; }
  void compute(ForceContext& ctx) override;

private:
  std::shared_ptr<const MagneticField> field_;
  Susceptibilities chi_;
};

/// The force between the induced point dipoles of two susceptible particles closer than
/// cutoff (r_i + r_j), over the longer-range pair list (physics.md §5.4, with r clamped to
/// r_i + r_j at overlap). Each particle's moment is V chi_eff B(x)/mu0 from the external field
/// at its centre (a ghost's from its own position); no torque on isotropic spheres.
/// With magnetic.update_every = K > 1 the forces are evaluated at the steps that are multiples
/// of K and held in between (the owned particles' sums in the field mag_f, which migrates and
/// is checkpointed, so a restart continues bit for bit). Where the field has one direction e
/// everywhere and there is no mutual induction, every moment is mu_i e and the pair loop takes
/// the short parallel-moment form (parallel_pair_terms), the same force to round-off.
class DipoleForces final : public ForceModel {
public:
  DipoleForces(const config::Case& c, std::shared_ptr<const MagneticField> field);
  const char* name() const override { return "dipoles"; }
  Phase phase() const override { return Phase::Magnetic; }
  /// Pairs up to cutoff (r_i + r_j): (cutoff - 1) d_max beyond contact.
  double reach() const override { return reach_; }
  void compute(ForceContext& ctx) override;
  /// With mutual induction: the moments (mag_m), refreshed on the ghosts every iteration.
  /// Held over K > 1 steps: the owned particles' dipole forces (mag_f).
  void declare_fields(ParticleStore& p) const override;
  /// Whether the pair loop takes the parallel-moment form (parallel_pair_terms).
  bool parallel_moments() const { return parallel_; }
  /// Evaluations (not held steps) since construction, on this rank.
  std::int64_t evaluations() const { return evaluations_; }
  /// With mutual induction: the largest relative change of a moment in the last iteration of
  /// the last evaluation (over all ranks) [-].
  double last_change() const { return last_change_; }

  /// Field of dipole m at r from it [T]: mu0/(4 pi r^3) [3 (m.r^) r^ - m].
  static Vec3 dipole_field(const Vec3& m, const Vec3& r);
  /// Force on i from j [N] for moments mi, mj [A m^2] at r = x_i - x_j (|r| > 0):
  /// 3 mu0 / (4 pi) [(mi.r) mj + (mj.r) mi + (mi.mj - 5 (mi.r)(mj.r) / r^2) r] / r^5 (the
  /// kernel's own formula, with r not normalized).
  static Vec3 pair_force(const Vec3& mi, const Vec3& mj, const Vec3& r) {
    Vec3 f;
    pair_force(mi[0], mi[1], mi[2], mj[0], mj[1], mj[2], r[0], r[1], r[2], f[0], f[1], f[2]);
    return f;
  }
  /// The same on components.
  static void pair_force(double mix, double miy, double miz, double mjx, double mjy, double mjz,
                         double rx, double ry, double rz, double& fx, double& fy, double& fz) {
    const double inv2 = 1.0 / (rx * rx + ry * ry + rz * rz);
    pair_terms(mix, miy, miz, mjx, mjy, mjz, rx, ry, rz, inv2,
               kPairConstant * inv2 * inv2 * std::sqrt(inv2), fx, fy, fz);
  }
  /// 3 mu0 / (4 pi) [T m / A]: the constant of the pair force.
  static constexpr double kPairConstant = 3.0 * kMu0 / (4.0 * std::numbers::pi);
  /// The pair force as k [(mi.r) mj + (mj.r) mi + (mi.mj - 5 (mi.r)(mj.r) inv2) r] for
  /// inv2 = 1/|r|^2, the one formula of pair_force() and of the pair loop's lanes: with
  /// k = kPairConstant / |r|^5 it is the force at r; with k = kPairConstant / (|r| c^4) it is
  /// the force at distance c along r (the bracket scales as s, so F(s r) = F(r) / s^4), what an
  /// overlapping pair feels at contact distance c.
  static void pair_terms(double mix, double miy, double miz, double mjx, double mjy, double mjz,
                         double rx, double ry, double rz, double inv2, double k, double& fx,
                         double& fy, double& fz) {
    const double a = mix * rx + miy * ry + miz * rz, b = mjx * rx + mjy * ry + mjz * rz;
    const double g = mix * mjx + miy * mjy + miz * mjz - 5.0 * a * b * inv2;
    fx = k * (a * mjx + b * mix + g * rx), fy = k * (a * mjy + b * miy + g * ry),
    fz = k * (a * mjz + b * miz + g * rz);
  }
  /// pair_terms() for parallel moments mi = mu_i e, mj = mu_j e (e a unit vector) with
  /// mm = mu_i mu_j: k mm [2 s e + (1 - 5 s^2 inv2) r], s = e.r (the same force, fewer operations
  /// and a smaller gather: what the pair loop runs when the field has one direction everywhere).
  static void parallel_pair_terms(double mm, double ex, double ey, double ez, double rx, double ry,
                                  double rz, double inv2, double k, double& fx, double& fy,
                                  double& fz) {
    const double s = ex * rx + ey * ry + ez * rz, km = k * mm;
    const double g = km * (1.0 - 5.0 * s * s * inv2), h = 2.0 * km * s;
    fx = h * ex + g * rx, fy = h * ey + g * ry, fz = h * ez + g * rz;
  }
  /// Interaction energy of the two dipoles [J]: -mu0/(4 pi r^3) [3 (mi.r^)(mj.r^) - mi.mj].
  static double pair_energy(const Vec3& mi, const Vec3& mj, const Vec3& r);

private:
  std::shared_ptr<const MagneticField> field_;
  Susceptibilities chi_;
  double cutoff_, reach_;
  /// The moments from the external field, then (mutual induction) iterated with the
  /// neighbours' fields; fills m (all slots) and on_.
  void moments(ForceContext& ctx, Vec3* m);
  /// Whether slots i and j interact: both susceptible and closer than the cutoff; r = x_i - x_j,
  /// taken at contact distance when they overlap.
  bool interacting(const ParticleStore& P, std::uint32_t i, std::uint32_t j, Vec3& r) const {
    if (!on_[j]) return false;
    const double rc = P.radius[i] + P.radius[j];
    r = P.x[i] - P.x[j];
    const double d2 = r.squaredNorm();
    if (d2 >= cutoff_ * cutoff_ * rc * rc || d2 == 0) return false;
    if (d2 < rc * rc) r *= rc / std::sqrt(d2); // overlap: as if touching
    return true;
  }
  /// What the pair loop reads of a slot, packed in one cache line: the position, the moment
  /// and the radius (a particle without a moment has m = 0, so its pairs' forces are 0).
  struct alignas(64) Slot {
    double x[3], m[3], radius, pad;
  };
  /// The same with parallel moments: the position, the moment along e_ and the radius.
  struct ParallelSlot {
    double x[3], mu, radius;
  };
  /// The pair sums into f (and, held, into the owned particles' mag_f), for any moments (S =
  /// Slot) or parallel ones (S = ParallelSlot).
  template <class S>
  void pair_sums(ForceContext& ctx, const Vec3* mom, Vec3* held, std::vector<S>& slots);
  std::vector<Slot> slot_;          ///< every slot (owned and ghost), per evaluation, scratch
  std::vector<ParallelSlot> pslot_; ///< the same with parallel moments, scratch
  /// Whether every moment is parallel to e_ (the field has one direction everywhere and there is
  /// no mutual induction): MagneticField::common_direction.
  bool parallel_ = false;
  Vec3 e_{0, 0, 1};
  int iterations_;
  int every_; ///< evaluate at the steps that are multiples of this, hold in between
  std::int64_t evaluations_ = 0;
  double last_change_ = 0;
  /// The pair sums into f (and, held, into the owned particles' mag_f).
  void evaluate(ForceContext& ctx, const Vec3* mom, Vec3* held);
  std::vector<Vec3> m_;           ///< moments of all slots (owned and ghost), scratch
  std::vector<char> on_;          ///< whether the slot's type is susceptible, scratch
  std::vector<double> coef_;      ///< V chi_eff / mu0 of each slot, scratch (mutual)
  std::vector<Vec3> bext_, bloc_; ///< external and local field of each slot, scratch (mutual)
};

} // namespace px::dem
