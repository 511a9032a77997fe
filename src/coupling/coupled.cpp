#include "px/coupling/coupled.hpp"

#include "px/core/error.hpp"
#include "px/coupling/drag.hpp"
#include "px/fluid/access.hpp"
#include "px/io/checkpoint.hpp"

#include <cmath>
#include <numbers>
#include <petscdmda.h>

namespace px::coupling {

namespace {
OwnedVec global_of(DM dm) {
  OwnedVec v;
  PX_CHECK_PETSC(DMCreateGlobalVector(dm, v.out()));
  return v;
}
OwnedVec local_of(DM dm) {
  OwnedVec v;
  PX_CHECK_PETSC(DMCreateLocalVector(dm, v.out()));
  return v;
}
/// Cloud-in-cell at fluid-cell centres: the transpose of FieldSampler's trilinear interpolation
/// of cell data, with its clamping at walls and its wrap at periodic sides. Calls
/// f(i, j, k, w) for each of the 8 nodes of x with a weight w > 0.
template <class F> void cic_nodes(const grid::StaggeredGrid& g, const Vec3& x, F&& f) {
  std::array<FieldSampler::Axis, 3> ax;
  for (int k = 0; k < 3; ++k)
    ax[k] = FieldSampler::axis(x[k], g.h(k), 0.5, 0, g.n(k) - 1, g.periodic(k));
  for (int cz = 0; cz < 2; ++cz)
    for (int cy = 0; cy < 2; ++cy)
      for (int cx = 0; cx < 2; ++cx) {
        const double w = (cx ? ax[0].t : 1 - ax[0].t) * (cy ? ax[1].t : 1 - ax[1].t) *
                         (cz ? ax[2].t : 1 - ax[2].t);
        if (w != 0)
          f(cx ? ax[0].i1 : ax[0].i0, cy ? ax[1].i1 : ax[1].i0, cz ? ax[2].i1 : ax[2].i0, w);
      }
}
} // namespace

CoupledSolver::CoupledSolver(MPI_Comm comm, const config::Case& c, bool quiet)
    : comm_(comm), c_(c), engine_(comm, c, quiet), dtratio_(c.coupling.dtratio) {
  if (!c.coupling.enabled)
    throw std::logic_error("CoupledSolver: the case has no fluid or no particles");
  if (c.run.integrator != config::Integrator::VelocityVerlet)
    throw InputError(fmt::format("run.integrator = \"{}\": a coupled case integrates the drag by "
                                 "the exponential velocity Verlet, so it needs \"{}\"",
                                 config::name(c.run.integrator),
                                 config::name(config::Integrator::VelocityVerlet)));
}

CoupledSolver::~CoupledSolver() {
  sampler_.reset(); // unbind before the vectors go (the handles destroy them after this body)
}

void CoupledSolver::make_fluid() {
  fluid_ = std::make_unique<fluid::Solver>(comm_, c_, engine_.decomposition());
  fluid_->initialize();
  if (c_.fluid.weight_gradient && c_.coupling.two_way) {
    // the mixture's weight: rho_f (V - V_p) + m_p per volume (one-way: the fluid's alone)
    const auto& p = engine_.particles();
    double loc[2] = {0, 0}, glob[2];
    for (std::size_t i = 0; i < p.n_owned; ++i)
      loc[0] += p.mass[i], loc[1] += 4.0 / 3.0 * std::numbers::pi * std::pow(p.radius[i], 3);
    MPI_Allreduce(loc, glob, 2, MPI_DOUBLE, MPI_SUM, comm_);
    const Vec3& L = c_.domain.size;
    const double V = L[0] * L[1] * L[2];
    fluid_->set_mixture_density((c_.fluid.density * (V - glob[1]) + glob[0]) / V);
  }
  voidage_ = std::make_unique<VoidageMesh>(engine_.decomposition(), c_.coupling,
                                           c_.largest_diameter(), c_.skin);
  const auto& g = fluid_->grid();
  PX_CHECK_PETSC(DMDACreateCompatibleDMDA(g.cell_dm(), 4, xdm_.out()));
  x_glob_ = global_of(xdm_), x_loc_ = local_of(xdm_);
  eps_f_ = global_of(g.cell_dm()), eps_l_ = local_of(g.cell_dm()), p_l_ = local_of(g.cell_dm());
  eps_l_kick_ = local_of(g.cell_dm());
  for (int k = 0; k < 3; ++k) {
    u_l_[k] = local_of(g.face_dm(k)), du_l_[k] = local_of(g.face_dm(k));
    du_g_[k] = global_of(g.face_dm(k));
  }
  // user force sources ([[fluid.sources]] kind "force") stay on top of the exchange
  bool any_force = false;
  for (const auto& s : c_.fluid.sources) any_force |= s.kind == config::Source::Kind::Force;
  for (int k = 0; k < 3 && any_force; ++k) {
    base_force_[k] = global_of(g.cell_dm());
    PX_CHECK_PETSC(VecCopy(fluid_->force_density(k), base_force_[k]));
  }
  for (int k = 0; k < 3; ++k) fluid_->force_density(k); // the exchange fields, saved and
  fluid_->drag_coefficient();                           // restored with the fluid
  sampler_ = std::make_unique<FieldSampler>(g);
  if (c_.coupling.cell_sampling) {
    for (int k = 0; k < 3; ++k) q_g_[k] = global_of(g.face_dm(k)), q_l_[k] = local_of(g.face_dm(k));
    ev_g_ = global_of(voidage_->dm()), ev_l_ = local_of(voidage_->dm());
  }
  if (c_.coupling.filter_width > 0) {
    const double sigma = c_.coupling.filter_width;
    filter_ = std::make_unique<GaussianFilter>(g, sigma);
    // The particle samples its own source through the filter and two cloud-in-cell tents (the
    // deposit to cell centres and the trilinear velocity sample, h^2 / 6 each) and the fluid's
    // cell-to-face mean of the force ([1/2, 1/2] along the force, h^2 / 4, a third of it on
    // the isotropic mean): s^2 = sigma^2 + (5/12) h^2, h^2 the mean over the resolved axes.
    double h2 = 0;
    int na = 0;
    for (int a = 0; a < 3; ++a)
      if (g.n(a) > 1) h2 += g.h(a) * g.h(a), ++na;
    h2 /= std::max(na, 1);
    self_s_ = std::sqrt(sigma * sigma + 5.0 / 12.0 * h2);
    if (c_.coupling.self_slip_correction) mobility_ = std::make_unique<SelfMobility>();
  }
  if (c_.coupling.wall_hindrance) walls_ = std::make_unique<WallHindrance>(c_);
  if (c_.magnetic.chain_drag.enabled) chains_ = std::make_unique<ChainDrag>(c_);
  for (int k = 0; k < 3; ++k)
    gv_[k] = global_of(voidage_->dm()), gv_loc_[k] = local_of(voidage_->dm());
}

void CoupledSolver::setup() {
  engine_.setup();
  make_fluid();
  if (c_.coupling.two_way) {
    {
      ScopedPhase s(timers_, Phase::Voidage);
      compute_voidage();
    }
    fluid_->set_voidage_now(eps_f_);
  } else { // one-way: the fluid keeps its voidage (1), and the particles see that field
    PX_CHECK_PETSC(VecCopy(fluid_->voidage(), eps_f_));
  }
  bind_fields();
  engine_.attach_fluid(this, true);
}

bool CoupledSolver::restore(const io::CheckpointReader& r) {
  const bool exact = engine_.restore(r); // forces (pressure force included) and drag state
  make_fluid();
  fluid_->restore(r);
  // the voidage the particles saw since the last fluid step is the fluid's current voidage
  PX_CHECK_PETSC(VecCopy(fluid_->voidage(), eps_f_));
  bind_fields();
  engine_.attach_fluid(this, false);
  // force_update = "fluid-step" from a file of a "substep" run: sample the kept force once
  if (c_.coupling.forces_per_fluid_step && !r.has("dem/fl_fp")) engine_.resample_kept_fluid_force();
  return exact;
}

void CoupledSolver::compute_voidage() {
  voidage_->compute(engine_.particles());
  voidage_->interpolate_to_fluid(fluid_->grid().cell_dm(), eps_f_);
  const auto& g = fluid_->grid();
  // The filter spreads each particle's volume like its force: the fluid's continuity then sees
  // a moving particle displace the fluid over sigma, not out of one cell (the displacement flow
  // the drag laws already contain). It keeps a constant field, so eps = 1 - F(solid) / V.
  if (filter_) filter_->apply(g.cell_dm(), eps_f_, eps_l_kick_); // eps_l_kick_: work space
  report_.voidage = watch_voidage(g.cell_dm(), eps_f_, c_.coupling, Vec3(g.h(0), g.h(1), g.h(2)));
}

double CoupledSolver::own_solid_fraction(const Vec3& x, double d) const {
  const auto& g = fluid_->grid();
  double f = std::numbers::pi / 6 * d * d * d / (g.h(0) * g.h(1) * g.h(2));
  for (int a = 0; a < 3; ++a) {
    AxisSplit dep;
    axis_split(c_.coupling.voidage_method, x[a], d, g.h(a), g.n(a), g.periodic(a), dep);
    double s = 0;
    if (c_.coupling.cell_sampling) { // gathered with the deposit's own weights
      for (int m = 0; m < dep.count; ++m)
        for (int q = 0; q < dep.count; ++q)
          s += dep.w[std::size_t(m)] * dep.w[std::size_t(q)] *
               filter_->weight(a, dep.first + q, dep.first + m);
    } else { // trilinear from the cell centres
      const auto ax = FieldSampler::axis(x[a], g.h(a), 0.5, 0, g.n(a) - 1, g.periodic(a));
      for (int m = 0; m < dep.count; ++m) {
        const int j = dep.first + m;
        s += dep.w[std::size_t(m)] *
             ((1 - ax.t) * filter_->weight(a, ax.i0, j) + ax.t * filter_->weight(a, ax.i1, j));
      }
    }
    f *= s;
  }
  return f;
}

template <class Law>
double CoupledSolver::corrected_beta(double eps_seen, double w, const Vec3& x, double d,
                                     double factor) const {
  // The largest share of the sampled slip the model may take as self-induced: M beta stays far
  // below it wherever the model holds (dilute: a few percent; dense: Brinkman-screened).
  constexpr double kMaxSelf = 0.5;
  const double rho = c_.fluid.density, mu = c_.fluid.viscosity, s = self_s_;
  const double own = own_solid_fraction(x, d);
  const double eps = std::clamp(eps_seen + own, c_.coupling.drag.min_voidage, 1.0);
  // the others' drag per volume, mean field: their solid fraction times this particle's beta
  const double phi_bg = std::max(0.0, 1.0 - eps_seen - own);
  const double vp = std::numbers::pi / 6 * d * d * d;
  const double c0 = 1.0 / (4 * std::numbers::pi * std::numbers::pi * mu * s);
  // fixed point: M and beta depend on the undisturbed slip; M beta changes little with it, so
  // two or three rounds reach 1e-3 of M beta (of the drag: 1e-3 M beta, ~5e-5)
  double slip = w, beta = factor * Law::beta({eps, slip, d, rho, mu}), mb = 0;
  for (int it = 0; it < 8; ++it) {
    const double bn = phi_bg * beta / vp * s * s / mu;
    const double next = std::min(kMaxSelf, (*mobility_)(rho * slip * s / mu, bn) * c0 * beta);
    const bool done = std::abs(next - mb) <= 1e-3 * next + 1e-12;
    mb = next, slip = w / (1 - mb);
    beta = factor * Law::beta({eps, slip, d, rho, mu});
    if (done) break;
  }
  return beta / (1 - mb);
}

void CoupledSolver::bind_fields() {
  const auto& g = fluid_->grid();
  sampler_->unbind();
  fluid::to_local(g.cell_dm(), eps_f_, eps_l_);
  fluid::to_local(g.cell_dm(), fluid_->pressure(), p_l_);
  for (int k = 0; k < 3; ++k) fluid::to_local(g.face_dm(k), fluid_->velocity(k), u_l_[k]);
  if (c_.coupling.cell_sampling) {
    superficial_velocity_and_cell_voidage();
    sampler_->bind(eps_l_, raw(q_l_), p_l_);
  } else {
    sampler_->bind(eps_l_, raw(u_l_), p_l_);
  }
  pressure_gradient_on_voidage_cells();
}

void CoupledSolver::superficial_velocity_and_cell_voidage() {
  const auto& g = fluid_->grid();
  fluid::to_local(g.cell_dm(), eps_f_, eps_l_kick_); // scratch until the next kick
  fluid::fill_zero_gradient_ghosts(g, eps_l_kick_);
  {
    fluid::CellView e(g.cell_dm(), eps_l_kick_, true);
    for (int c = 0; c < 3; ++c) {
      fluid::FaceView u(g.face_dm(c), u_l_[c], true), q(g.face_dm(c), q_g_[c]);
      const auto& b = g.faces(c);
      for (int k = b.lo[2]; k < b.hi[2]; ++k)
        for (int j = b.lo[1]; j < b.hi[1]; ++j)
          for (int i = b.lo[0]; i < b.hi[0]; ++i) {
            const fluid::Idx f{i, j, k};
            q(f) = fluid::face_voidage(e, c, f) * u(f);
          }
    }
  }
  for (int c = 0; c < 3; ++c) fluid::to_local(g.face_dm(c), q_g_[c], q_l_[c]);
  // the voidage the deposit weights gather: the fluid's on its cells (ratio 1: the same
  // layout), else the voidage mesh's own
  const bool same = voidage_->ratio() == std::array<int, 3>{1, 1, 1};
  PX_CHECK_PETSC(VecCopy(same ? Vec(eps_f_) : voidage_->voidage(), ev_g_));
  PX_CHECK_PETSC(DMGlobalToLocalBegin(voidage_->dm(), ev_g_, INSERT_VALUES, ev_l_));
  PX_CHECK_PETSC(DMGlobalToLocalEnd(voidage_->dm(), ev_g_, INSERT_VALUES, ev_l_));
}

void CoupledSolver::pressure_gradient_on_voidage_cells() {
  // Fluid cell c gets the mean of its two face gradients (P_{c+1} - P_{c-1}) / 2h: the fluid
  // weights face f's pressure force by eps_f = 1 - (phi_{c-1} + phi_c) / 2, so cell c's solid
  // fraction misses half of each of its two faces. At a wall (or the outlet) the cell takes
  // its one interior face, (P_1 - P_0) / h: the fluid has no pressure force on a boundary face,
  // and the particle gets its full buoyancy (the wall carries the difference). A voidage cell
  // of ratio r takes the mean over its r^3 fluid cells.
  const auto& g = fluid_->grid();
  const auto& r = voidage_->ratio();
  const auto& vb = voidage_->cells();
  fluid::GridView P(g.cell_dm(), p_l_, true);
  std::array<fluid::GridView, 3> G{fluid::GridView(voidage_->dm(), gv_[0]),
                                   fluid::GridView(voidage_->dm(), gv_[1]),
                                   fluid::GridView(voidage_->dm(), gv_[2])};
  const double inv_r3 = 1.0 / (r[0] * r[1] * r[2]);
  for (int K = vb.lo[2]; K < vb.hi[2]; ++K)
    for (int J = vb.lo[1]; J < vb.hi[1]; ++J)
      for (int I = vb.lo[0]; I < vb.hi[0]; ++I) {
        Vec3 s = Vec3::Zero();
        for (int k = K * r[2]; k < (K + 1) * r[2]; ++k)
          for (int j = J * r[1]; j < (J + 1) * r[1]; ++j)
            for (int i = I * r[0]; i < (I + 1) * r[0]; ++i) {
              const fluid::Idx q{i, j, k};
              for (int a = 0; a < 3; ++a) {
                const int n = g.n(a);
                if (n == 1 && !g.periodic(a)) continue;
                fluid::Idx lo = fluid::shift(q, a, -1), hi = fluid::shift(q, a, 1);
                double span = 2 * g.h(a);
                if (!g.periodic(a) && q[a] == 0) lo = q, span = g.h(a);
                if (!g.periodic(a) && q[a] == n - 1) hi = q, span = g.h(a);
                s[a] += (P(hi) - P(lo)) / span;
              }
            }
        for (int a = 0; a < 3; ++a) G[a](I, J, K) = s[a] * inv_r3;
      }
  if (filter_) {
    // The fluid's voidage is F(solid): the gather takes F g, the transpose (F is symmetric),
    // so sum_i V_i (W F g)_i = sum_c F(solid)_c g_c still holds. x_glob_ is free here (the
    // voidage cells are the fluid cells: the filter needs voidage_ratio = 1).
    for (int a = 0; a < 3; ++a) PX_CHECK_PETSC(VecStrideScatter(gv_[a], a, x_glob_, INSERT_VALUES));
    filter_->apply(xdm_, x_glob_, x_loc_);
    for (int a = 0; a < 3; ++a) PX_CHECK_PETSC(VecStrideGather(x_glob_, a, gv_[a], INSERT_VALUES));
  }
  for (int a = 0; a < 3; ++a) {
    PX_CHECK_PETSC(DMGlobalToLocalBegin(voidage_->dm(), gv_[a], INSERT_VALUES, gv_loc_[a]));
    PX_CHECK_PETSC(DMGlobalToLocalEnd(voidage_->dm(), gv_[a], INSERT_VALUES, gv_loc_[a]));
  }
}

void CoupledSolver::evaluate(const dem::ParticleStore& p, const Vec3* v_slip, double* k, Vec3* ku,
                             Vec3* fp) {
  const double rho = c_.fluid.density, mu = c_.fluid.viscosity;
  const double lo = c_.coupling.drag.min_voidage;
  const FieldSampler& S = *sampler_;
  const std::size_t n = p.n_owned;
  grad_p_.resize(n);
  const bool cell = c_.coupling.cell_sampling;
  if (cell) // the deposit cells' voidage in the pressure-gradient gather's pass
    eps_cell_.resize(n), voidage_->gather(p, raw(gv_loc_), ev_l_, grad_p_.data(), eps_cell_.data());
  else
    voidage_->gather(p, raw(gv_loc_), grad_p_.data());
  const Vec3 G = fluid_->mean_pressure_gradient(); // periodic axes: P = P' + G.x
  const double field_f = engine_.field_factor(), g_abs = engine_.gravity().norm();

  with_drag_law(c_.coupling.drag.law, [&](auto L) {
    using Law = decltype(L);
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3& x = p.x[i];
      const double d = 2.0 * p.radius[i];
      // "cell": the deposit cells' voidage, and the superficial velocity over it
      const double e_seen = cell ? eps_cell_[i] : S.voidage(x);
      const double eps = std::clamp(e_seen, lo, 1.0);
      const Vec3 u = cell ? Vec3(S.velocity(x) / eps) : S.velocity(x);
      const double w = (u - v_slip[i]).norm();
      // the wall hindrance multiplies the law, inside the self-slip correction: the particle's
      // own disturbance is that of its whole drag; so does the chain drag reduction
      const double f = (walls_ ? walls_->factor(p.type[i], d) : 1.0) *
                       (chains_ ? chains_->factor(p, i, field_f, g_abs) : 1.0);
      const double beta =
          mobility_ ? corrected_beta<Law>(e_seen, w, x, d, f) : f * Law::beta({eps, w, d, rho, mu});
      k[i] = beta * p.inv_mass[i];
      ku[i] = k[i] * u;
      fp[i] = pressure_gradient_force(d, grad_p_[i] + G);
    }
    return 0;
  });
}

void CoupledSolver::deposit_exchange() {
  // Cloud-in-cell onto fluid-cell centres (cic_nodes).
  const auto& g = fluid_->grid();
  const auto& P = engine_.particles();
  const double dtf = dtratio_ * c_.run.dt, vol = g.h(0) * g.h(1) * g.h(2);
  PX_CHECK_PETSC(VecSet(x_loc_, 0.0));
  PetscScalar**** a;
  PX_CHECK_PETSC(DMDAVecGetArrayDOF(xdm_, x_loc_, &a));
  double loc[3] = {0, 0, 0};
  for (std::size_t i = 0; i < P.n_owned; ++i) {
    const double q = -std::expm1(-P.fl_k[i] * dtf);  // 1 - exp(-k dt_f)
    const Vec3 f = P.fl_j[i] * (-1.0 / (dtf * vol)); // on the fluid
    const double b = P.mass[i] * q / (dtf * vol);
    for (int kk = 0; kk < 3; ++kk) loc[kk] += P.fl_j[i][kk];
    cic_nodes(g, P.x[i], [&](int ci, int cj, int ck, double w) {
      PetscScalar* cell = a[ck][cj][ci];
      cell[0] += w * f[0], cell[1] += w * f[1], cell[2] += w * f[2], cell[3] += w * b;
    });
  }
  PX_CHECK_PETSC(DMDAVecRestoreArrayDOF(xdm_, x_loc_, &a));
  PX_CHECK_PETSC(VecSet(x_glob_, 0.0));
  PX_CHECK_PETSC(DMLocalToGlobalBegin(xdm_, x_loc_, ADD_VALUES, x_glob_));
  PX_CHECK_PETSC(DMLocalToGlobalEnd(xdm_, x_loc_, ADD_VALUES, x_glob_));
  if (filter_) filter_->apply(xdm_, x_glob_, x_loc_);
  for (int k = 0; k < 3; ++k) {
    Vec fd = fluid_->force_density(k);
    PX_CHECK_PETSC(VecStrideGather(x_glob_, k, fd, INSERT_VALUES));
    if (base_force_[k]) PX_CHECK_PETSC(VecAXPY(fd, 1.0, base_force_[k]));
  }
  PX_CHECK_PETSC(VecStrideGather(x_glob_, 3, fluid_->drag_coefficient(), INSERT_VALUES));
  double glob[3];
  MPI_Allreduce(loc, glob, 3, MPI_DOUBLE, MPI_SUM, comm_);
  report_.drag_impulse = Vec3(glob[0], glob[1], glob[2]);
}

void CoupledSolver::kick_particles() {
  // The implicit part of the fluid's drag, -B (u^{n+1} - u^n), goes back to the particles, each
  // its share of it: particle i put m q W_ic / (dt_f V) into cell c's B, and the fluid applies
  // B to face f as eps_f^2 mean over the two cells of B / eps^2. So cell c carries
  // du_c = sum over its two faces f along each axis of (eps_f / eps_c)^2 du_f / 2, and particle
  // i gets q sum_c W_ic du_c with the deposit's cloud-in-cell weights W: what the fluid lost.
  const auto& g = fluid_->grid();
  auto& P = engine_.particles();
  const double dtf = dtratio_ * c_.run.dt;
  for (int k = 0; k < 3; ++k) {
    PX_CHECK_PETSC(VecWAXPY(du_g_[k], -1.0, fluid_->velocity_old(k), fluid_->velocity(k)));
    fluid::to_local(g.face_dm(k), du_g_[k], du_l_[k]);
  }
  {
    // cell values (owned cells, then the halo) into x_glob_ components 0-2
    fluid::to_local(g.cell_dm(), fluid_->voidage(), eps_l_kick_);
    fluid::fill_zero_gradient_ghosts(g, eps_l_kick_);
    fluid::CellView e(g.cell_dm(), eps_l_kick_, true);
    std::array<fluid::FaceView, 3> du{fluid::FaceView(g.face_dm(0), du_l_[0], true),
                                      fluid::FaceView(g.face_dm(1), du_l_[1], true),
                                      fluid::FaceView(g.face_dm(2), du_l_[2], true)};
    PetscScalar**** a;
    PX_CHECK_PETSC(DMDAVecGetArrayDOF(xdm_, x_glob_, &a));
    const auto& b = g.cells();
    for (int k = b.lo[2]; k < b.hi[2]; ++k)
      for (int j = b.lo[1]; j < b.hi[1]; ++j)
        for (int i = b.lo[0]; i < b.hi[0]; ++i) {
          const fluid::Idx q{i, j, k};
          const double ec = e(q);
          for (int c = 0; c < 3; ++c) {
            const fluid::Idx hi = fluid::shift(q, c, 1);
            const double rl = fluid::face_voidage(e, c, q) / ec,
                         rh = fluid::face_voidage(e, c, hi) / ec;
            a[k][j][i][c] = 0.5 * (rl * rl * du[c](q) + rh * rh * du[c](hi));
          }
          a[k][j][i][3] = 0;
        }
    PX_CHECK_PETSC(DMDAVecRestoreArrayDOF(xdm_, x_glob_, &a));
    // the filter is symmetric: it hands back through the same kernel the deposit spread over
    if (filter_) filter_->apply(xdm_, x_glob_, x_loc_);
    PX_CHECK_PETSC(DMGlobalToLocalBegin(xdm_, x_glob_, INSERT_VALUES, x_loc_));
    PX_CHECK_PETSC(DMGlobalToLocalEnd(xdm_, x_glob_, INSERT_VALUES, x_loc_));
  }
  PetscScalar**** a;
  PX_CHECK_PETSC(DMDAVecGetArrayDOF(xdm_, x_loc_, &a));
  for (std::size_t i = 0; i < P.n_owned; ++i) {
    Vec3 du = Vec3::Zero();
    cic_nodes(g, P.x[i], [&](int ci, int cj, int ck, double w) {
      const PetscScalar* cell = a[ck][cj][ci];
      du += w * Vec3(cell[0], cell[1], cell[2]);
    });
    const double q = -std::expm1(-P.fl_k[i] * dtf);
    P.v[i] += q * du;
    P.fl_j[i].setZero(); // the next fluid step's impulses start here
  }
  PX_CHECK_PETSC(DMDAVecRestoreArrayDOF(xdm_, x_loc_, &a));
}

void CoupledSolver::fluid_step() {
  const bool two_way = c_.coupling.two_way;
  {
    ScopedPhase s(timers_, Phase::Voidage);
    if (two_way) {
      compute_voidage();
      deposit_exchange();
    } else { // one-way: the particles see the fluid's own field, voidage 1
      sum_drag_impulse();
    }
  }
  {
    ScopedPhase s(timers_, Phase::Fluid);
    sampler_->unbind();
    if (two_way) fluid_->set_next_voidage(eps_f_);
    report_.fluid = fluid_->step(dtratio_ * c_.run.dt);
  }
  ScopedPhase s(timers_, Phase::Voidage);
  if (two_way) {
    kick_particles();
  } else { // no reaction on the fluid, so no implicit part to hand back
    auto& P = engine_.particles();
    for (std::size_t i = 0; i < P.n_owned; ++i) P.fl_j[i].setZero();
  }
  bind_fields();
  engine_.refresh_fluid();
}

void CoupledSolver::sum_drag_impulse() {
  const auto& P = engine_.particles();
  double loc[3] = {0, 0, 0}, glob[3];
  for (std::size_t i = 0; i < P.n_owned; ++i)
    for (int k = 0; k < 3; ++k) loc[k] += P.fl_j[i][k];
  MPI_Allreduce(loc, glob, 3, MPI_DOUBLE, MPI_SUM, comm_);
  report_.drag_impulse = Vec3(glob[0], glob[1], glob[2]);
}

std::vector<double> CoupledSolver::layer_voidage() const {
  const auto& g = fluid_->grid();
  const auto& b = g.cells();
  std::vector<double> loc(std::size_t(g.n(2)), 0.0), out(loc.size());
  fluid::CellView e(g.cell_dm(), fluid_->voidage(), true);
  for (int k = b.lo[2]; k < b.hi[2]; ++k)
    for (int j = b.lo[1]; j < b.hi[1]; ++j)
      for (int i = b.lo[0]; i < b.hi[0]; ++i) loc[std::size_t(k)] += e(i, j, k);
  MPI_Allreduce(loc.data(), out.data(), int(loc.size()), MPI_DOUBLE, MPI_SUM, comm_);
  for (double& x : out) x /= double(g.n(0)) * g.n(1);
  return out;
}

double CoupledSolver::inlet_pressure() const {
  const auto& g = fluid_->grid();
  const auto& b = g.cells();
  double loc = 0, glob = 0;
  if (b.lo[2] == 0) {
    fluid::CellView e(g.cell_dm(), fluid_->voidage(), true);
    fluid::CellView f(g.cell_dm(), fluid_->force_density(2), true);
    for (int j = b.lo[1]; j < b.hi[1]; ++j)
      for (int i = b.lo[0]; i < b.hi[0]; ++i) loc += f(i, j, 0) / e(i, j, 0);
  }
  MPI_Allreduce(&loc, &glob, 1, MPI_DOUBLE, MPI_SUM, comm_);
  const double f_over_eps = glob / (double(g.n(0)) * g.n(1));
  return fluid_->layer_mean_pressure(0) -
         0.5 * g.h(2) * (c_.fluid.density * fluid_->gravity()[2] + f_over_eps);
}

Vec3 CoupledSolver::fluid_momentum() const {
  const auto& g = fluid_->grid();
  const OwnedVec el = local_of(g.cell_dm()); // eps_l_ is bound read-only to the sampler
  fluid::to_local(g.cell_dm(), fluid_->voidage(), el);
  fluid::fill_zero_gradient_ghosts(g, el);
  double loc[3] = {0, 0, 0};
  {
    fluid::CellView e(g.cell_dm(), el, true);
    const double vol = g.h(0) * g.h(1) * g.h(2), rho = c_.fluid.density;
    for (int c = 0; c < 3; ++c) {
      fluid::FaceView u(g.face_dm(c), fluid_->velocity(c), true);
      const auto& b = g.faces(c);
      for (int k = b.lo[2]; k < b.hi[2]; ++k)
        for (int j = b.lo[1]; j < b.hi[1]; ++j)
          for (int i = b.lo[0]; i < b.hi[0]; ++i) {
            const fluid::Idx q{i, j, k};
            // a wall face carries no fluid (u = 0 there); half-volume faces are not on walls
            loc[c] += rho * fluid::face_voidage(e, c, q) * u(q) * vol;
          }
    }
  }
  double glob[3];
  MPI_Allreduce(loc, glob, 3, MPI_DOUBLE, MPI_SUM, comm_);
  return Vec3(glob[0], glob[1], glob[2]);
}

} // namespace px::coupling
