/// SIMPLE on the staggered grid. See solver.hpp for the conventions and docs/design.md
/// ("Fluid") for the discretisation, written out face by face.
#include "px/fluid/solver.hpp"

#include "px/core/error.hpp"
#include "px/core/log.hpp"
#include "px/core/random.hpp"
#include "px/fluid/access.hpp"
#include "px/fluid/inlet.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <limits>
#include <numbers>
#include <optional>
#include <petscdmda.h>

namespace px::fluid {

using config::FaceBC;

namespace {
constexpr double kFourThirds = 4.0 / 3.0;

double van_leer(double r) {
  return (r + std::abs(r)) / (1.0 + std::abs(r));
}

/// Bounded high-order face value minus the upwind value (van Leer), from upwind-upwind (uu),
/// upwind (u) and downwind (d) values.
double tvd_correction(double uu, double u, double d) {
  const double den = d - u;
  if (std::abs(den) < 1e-300) return 0.0;
  return 0.5 * van_leer((u - uu) / den) * den;
}

OwnedVec create_global(DM dm) {
  OwnedVec v;
  PX_CHECK_PETSC(DMCreateGlobalVector(dm, v.out()));
  PX_CHECK_PETSC(VecSet(v, 0.0));
  return v;
}
OwnedVec create_local(DM dm) {
  OwnedVec v;
  PX_CHECK_PETSC(DMCreateLocalVector(dm, v.out()));
  PX_CHECK_PETSC(VecSet(v, 0.0));
  return v;
}
} // namespace

Solver::Solver(MPI_Comm comm, const config::Case& c, const grid::Decomposition& dec)
    : comm_(comm), case_(c), f_(c.fluid), grid_(dec), coupled_(c.coupling.enabled) {
  mixture_density_ = f_.density;
  DM cdm = grid_.cell_dm();
  p_ = create_global(cdm), p_loc_ = create_local(cdm);
  pc_ = create_global(cdm), pc_loc_ = create_local(cdm);
  eps_ = create_global(cdm), eps_loc_ = create_local(cdm);
  eps_old_ = create_global(cdm), eps_old_loc_ = create_local(cdm);
  bp_ = create_global(cdm);
  PX_CHECK_PETSC(DMCreateMatrix(grid_.cell_matrix_dm(), Ap_.out()));
  // at most 7 entries a row (the star stencil), every row owned
  coo_p_.emplace(grid_.cell_matrix_dm(), 7 * std::size_t(grid_.cells().size()));
  for (int k = 0; k < 3; ++k) {
    DM fdm = grid_.face_dm(k);
    u_[k] = create_global(fdm), u_loc_[k] = create_local(fdm), u_old_[k] = create_global(fdm);
    d_[k] = create_global(fdm), d_loc_[k] = create_local(fdm), b_[k] = create_global(fdm);
    PX_CHECK_PETSC(DMCreateMatrix(grid_.face_matrix_dm(k), A_[k].out()));
    coo_u_[k].emplace(grid_.face_matrix_dm(k), 7 * std::size_t(grid_.faces(k).size()));
    work_[k] = create_global(fdm);
    PX_CHECK_PETSC(KSPCreate(comm_, kspm_[k].out()));
    setup_ksp(kspm_[k], f_.momentum, "mom_", false);
  }
  PX_CHECK_PETSC(KSPCreate(comm_, kspp_.out()));
  setup_ksp(kspp_, f_.pressure, nullptr, true);
  if (f_.closed()) {
    PX_CHECK_PETSC(MatNullSpaceCreate(comm_, PETSC_TRUE, 0, nullptr, nullspace_.out()));
    PX_CHECK_PETSC(MatSetNullSpace(Ap_, nullspace_));
    PX_CHECK_PETSC(MatSetTransposeNullSpace(Ap_, nullspace_));
  }
  for (const auto& s : f_.sources) has_ergun_ = has_ergun_ || s.kind == config::Source::Kind::Ergun;
  inlet_profile();
  timeline_ = timeline::Timeline(c);
  apply_timeline(0.0);
  hist_.reserve(std::size_t(f_.simple.max_iterations) + 1);
  max_cross_section_ =
      std::max({grid_.area(0) * grid_.n(1) * grid_.n(2), grid_.area(1) * grid_.n(0) * grid_.n(2),
                grid_.area(2) * grid_.n(0) * grid_.n(1)});
}

Solver::~Solver() = default; // the handles destroy the PETSc objects

void check_solver_types(MPI_Comm comm, const config::Fluid& f) {
  // PETSc reports an unknown type through its error handler: silence it and turn the code into
  // an InputError naming the case key (or the command-line option, which wins over the case).
  struct Which {
    const config::SolverOptions& o;
    const char* table;
    const char* prefix;
  };
  for (const Which& w : {Which{f.pressure, "pressure_solver", nullptr},
                         Which{f.momentum, "momentum_solver", "mom_"}}) {
    OwnedKSP ksp;
    PX_CHECK_PETSC(KSPCreate(comm, ksp.out()));
    PetscPushErrorHandler(PetscReturnErrorHandler, nullptr);
    std::string bad;
    PC pc = nullptr;
    if (w.prefix) KSPSetOptionsPrefix(ksp, w.prefix);
    if (KSPSetType(ksp, w.o.ksp_type.c_str()))
      bad =
          fmt::format("fluid.{}.ksp_type = \"{}\" is not a PETSc KSP type", w.table, w.o.ksp_type);
    else if (KSPGetPC(ksp, &pc) || PCSetType(pc, w.o.pc_type.c_str()))
      bad = fmt::format("fluid.{}.pc_type = \"{}\" is not a PETSc PC type (or PETSc was built "
                        "without it)",
                        w.table, w.o.pc_type);
    else if (KSPSetFromOptions(ksp))
      bad = fmt::format("the command-line options -{0}ksp_type / -{0}pc_type for "
                        "fluid.{1} name a type PETSc does not have",
                        w.prefix ? w.prefix : "", w.table);
    PetscPopErrorHandler();
    if (!bad.empty())
      throw InputError(bad +
                       " (KSP types: cg, gmres, bcgs, richardson, ...; PC types: gamg, hypre, "
                       "jacobi, bjacobi, sor, ilu, none, ...; see the PETSc manual)");
  }
}

void Solver::setup_ksp(KSP ksp, const config::SolverOptions& o, const char* prefix, bool pressure) {
  if (prefix) PX_CHECK_PETSC(KSPSetOptionsPrefix(ksp, prefix));
  PX_CHECK_PETSC(KSPSetType(ksp, o.ksp_type.c_str()));
  PC pc;
  PX_CHECK_PETSC(KSPGetPC(ksp, &pc));
  PX_CHECK_PETSC(PCSetType(pc, o.pc_type.c_str()));
  if (o.pc_type == "sor") PX_CHECK_PETSC(PCSORSetOmega(pc, o.sor_omega));
  PX_CHECK_PETSC(KSPSetTolerances(ksp, o.rtol, o.atol, PETSC_DEFAULT, o.max_iterations));
  if (o.norm == "unpreconditioned") PX_CHECK_PETSC(KSPSetNormType(ksp, KSP_NORM_UNPRECONDITIONED));
  if (o.norm == "preconditioned") PX_CHECK_PETSC(KSPSetNormType(ksp, KSP_NORM_PRECONDITIONED));
  if (!pressure) {
    // Warm start from the current iterate, and measure rtol against the initial residual, so
    // every SIMPLE iteration cuts the momentum residual by rtol however close it already is.
    PX_CHECK_PETSC(KSPSetInitialGuessNonzero(ksp, PETSC_TRUE));
    PX_CHECK_PETSC(KSPConvergedDefaultSetUIRNorm(ksp));
  }
  // The pressure correction tends to zero: always start it from zero (pitfalls.md).
  PX_CHECK_PETSC(KSPSetFromOptions(ksp)); // command-line options win over the case file
  PCType t;
  PX_CHECK_PETSC(PCGetType(pc, &t));
  // PETSc's Richardson has a fast path for PCs with their own Richardson sweep (SOR) that runs
  // max_it sweeps without ever testing rtol; a monitor switches it to the checked path.
  KSPType kt;
  PX_CHECK_PETSC(KSPGetType(ksp, &kt));
  if (kt && std::string(kt) == KSPRICHARDSON)
    PX_CHECK_PETSC(KSPMonitorSet(
        ksp, [](KSP, PetscInt, PetscReal, void*) -> PetscErrorCode { return 0; }, nullptr,
        nullptr));
  if (pressure && t && std::string(t) == PCGAMG)
    PX_CHECK_PETSC(PCGAMGSetReuseInterpolation(pc, PETSC_TRUE));
}

Vec Solver::force_density(int c) {
  if (!force_[c]) {
    force_[c] = create_global(grid_.cell_dm());
    force_loc_[c] = create_local(grid_.cell_dm());
  }
  return force_[c];
}

Vec Solver::drag_coefficient() {
  if (!beta_) {
    beta_ = create_global(grid_.cell_dm());
    beta_loc_ = create_local(grid_.cell_dm());
  }
  return beta_;
}

// ---- prescribed fields ------------------------------------------------------------------------

void Solver::set_prescribed_voidage(double t, Vec eps) {
  const auto& v = f_.voidage;
  const auto& b = grid_.cells();
  CellView e(grid_.cell_dm(), eps);
  for (int k = b.lo[2]; k < b.hi[2]; ++k)
    for (int j = b.lo[1]; j < b.hi[1]; ++j)
      for (int i = b.lo[0]; i < b.hi[0]; ++i) {
        const Vec3 x = grid_.centre(i, j, k);
        double val = v.value;
        for (const auto& [r, rv] : v.regions)
          if (r.contains(x)) val = rv;
        if (v.random) {
          const std::uint64_t cell =
              std::uint64_t(i) + std::uint64_t(grid_.n(0)) * (j + std::uint64_t(grid_.n(1)) * k);
          val = v.random_min + (v.random_max - v.random_min) * hash_uniform(v.random_seed, cell, 0);
        }
        if (v.wave_amplitude > 0)
          val += v.wave_amplitude *
                 std::sin(2 * std::numbers::pi * (x[2] - v.wave_speed * t) / v.wave_length);
        e(i, j, k) = val;
      }
}

void Solver::set_prescribed_sources() {
  bool any_force = false;
  for (const auto& s : f_.sources) any_force = any_force || s.kind == config::Source::Kind::Force;
  if (any_force) {
    const auto& b = grid_.cells();
    for (int c = 0; c < 3; ++c) {
      force_density(c);
      CellView fv(grid_.cell_dm(), force_[c]);
      for (int k = b.lo[2]; k < b.hi[2]; ++k)
        for (int j = b.lo[1]; j < b.hi[1]; ++j)
          for (int i = b.lo[0]; i < b.hi[0]; ++i) {
            double val = 0;
            for (const auto& s : f_.sources)
              if (s.kind == config::Source::Kind::Force && s.region.contains(grid_.centre(i, j, k)))
                val += s.force[c];
            fv(i, j, k) = val;
          }
    }
  }
  if (has_ergun_) drag_coefficient();
}

void Solver::update_ergun() {
  // beta = 150 mu (1-eps)^2 / (eps d^2) + 1.75 rho (1-eps) |u| / d with the cell's interstitial
  // speed of the current iterate (Picard: converges with SIMPLE).
  const auto& b = grid_.cells();
  CellView beta(grid_.cell_dm(), beta_);
  CellView e(grid_.cell_dm(), eps_loc_, true);
  std::array<FaceView, 3> u{FaceView(grid_.face_dm(0), u_loc_[0], true),
                            FaceView(grid_.face_dm(1), u_loc_[1], true),
                            FaceView(grid_.face_dm(2), u_loc_[2], true)};
  for (int k = b.lo[2]; k < b.hi[2]; ++k)
    for (int j = b.lo[1]; j < b.hi[1]; ++j)
      for (int i = b.lo[0]; i < b.hi[0]; ++i) {
        double val = 0;
        for (const auto& s : f_.sources) {
          if (s.kind != config::Source::Kind::Ergun || !s.region.contains(grid_.centre(i, j, k)))
            continue;
          // cell interstitial velocity from the mean superficial flux of its two faces
          const Idx cell{i, j, k};
          double speed2 = 0;
          for (int a = 0; a < 3; ++a) {
            const Idx hi = shift(cell, a, 1);
            const double ua =
                0.5 * (face_voidage(e, a, cell) * u[a](cell) + face_voidage(e, a, hi) * u[a](hi)) /
                e(cell);
            speed2 += ua * ua;
          }
          const double speed = std::sqrt(speed2);
          const double ev = e(i, j, k), dd = s.diameter;
          val += 150.0 * f_.viscosity * (1 - ev) * (1 - ev) / (ev * dd * dd) +
                 1.75 * f_.density * (1 - ev) * speed / dd;
        }
        beta(i, j, k) = val;
      }
}

void Solver::fill_voidage_ghosts() {
  for (Vec l : {eps_loc_.get(), eps_old_loc_.get()}) fill_zero_gradient_ghosts(grid_, l);
}

// ---- boundary values --------------------------------------------------------------------------

void Solver::inlet_profile() {
  if (f_.bc[4] != FaceBC::Inlet) return;
  inlet_u_ = inlet_superficial_velocity(comm_, f_.inlet, grid_);
}

double Solver::inflow() const {
  if (f_.bc[4] != FaceBC::Inlet) return 0.0;
  double s = 0;
  for (double v : inlet_u_) s += v;
  double g = 0;
  MPI_Allreduce(&s, &g, 1, MPI_DOUBLE, MPI_SUM, comm_);
  return f_.density * inlet_factor_ * g * grid_.area(2);
}

void Solver::set_boundary_values() {
  // Normal velocity on the boundary faces: 0 on walls, the inlet velocity at the bottom
  // (superficial / eps of the first cell: the face voidage is zero-gradient there).
  CellView e(grid_.cell_dm(), eps_loc_, true);
  for (int c = 0; c < 3; ++c) {
    if (grid_.periodic(c)) continue;
    const auto& fb = grid_.faces(c);
    FaceView u(grid_.face_dm(c), u_[c]);
    const int n = grid_.n(c);
    for (int k = fb.lo[2]; k < fb.hi[2]; ++k)
      for (int j = fb.lo[1]; j < fb.hi[1]; ++j)
        for (int i = fb.lo[0]; i < fb.hi[0]; ++i) {
          const Idx f{i, j, k};
          if (f[c] == 0) {
            if (c == 2 && f_.bc[4] == FaceBC::Inlet) {
              const auto& cb = grid_.cells();
              const std::size_t q =
                  std::size_t(j - cb.lo[1]) * std::size_t(cb.hi[0] - cb.lo[0]) + (i - cb.lo[0]);
              u(f) = inlet_factor_ * inlet_u_[q] / e(i, j, 0);
            } else {
              u(f) = 0.0;
            }
          } else if (f[c] == n && !(c == 2 && f_.bc[5] == FaceBC::Outlet)) {
            u(f) = 0.0;
          }
        }
  }
}

void Solver::initialize() {
  time_ = 0;
  nsteps_ = 0;
  apply_timeline(0.0);
  set_prescribed_voidage(0.0, eps_);
  PX_CHECK_PETSC(VecCopy(eps_, eps_old_));
  set_prescribed_sources();
  for (int c = 0; c < 3; ++c) {
    if (force_[c]) to_local(grid_.cell_dm(), force_[c], force_loc_[c]);
  }
  to_local(grid_.cell_dm(), eps_, eps_loc_);
  to_local(grid_.cell_dm(), eps_old_, eps_old_loc_);
  fill_voidage_ghosts();
  // Hydrostatic pressure referred to the top centre (P = P_out there), so the discrete momentum
  // balance eps_f (P_- - P_+) A + eps_f rho g dV = 0 holds exactly at rest.
  {
    const auto& b = grid_.cells();
    CellView p(grid_.cell_dm(), p_);
    const Vec3 ref(0.5 * grid_.n(0) * grid_.h(0), 0.5 * grid_.n(1) * grid_.h(1),
                   f_.closed() ? 0.5 * grid_.n(2) * grid_.h(2) : grid_.n(2) * grid_.h(2));
    const double p0 = f_.closed() ? 0.0 : outlet_pressure_;
    // along a periodic axis no hydrostatic gradient can stand (gravity accelerates the fluid)
    Vec3 g = gravity_;
    for (int a = 0; a < 3; ++a)
      if (grid_.periodic(a)) g[a] = 0;
    for (int k = b.lo[2]; k < b.hi[2]; ++k)
      for (int j = b.lo[1]; j < b.hi[1]; ++j)
        for (int i = b.lo[0]; i < b.hi[0]; ++i)
          p(i, j, k) = p0 + f_.density * g.dot(grid_.centre(i, j, k) - ref);
  }
  for (int c = 0; c < 3; ++c) PX_CHECK_PETSC(VecSet(u_[c], f_.initial_velocity[c]));
  set_boundary_values();
}

double Solver::velocity_scale() const {
  double s = 1e-9; // floor: a fluid at rest still gets a finite residual scale
  for (int c = 0; c < 3; ++c) {
    PetscReal m;
    PX_CHECK_PETSC(VecNorm(u_[c], NORM_INFINITY, &m));
    s = std::max(s, double(m));
  }
  double in = 0;
  for (double v : inlet_u_) in = std::max(in, std::abs(v * inlet_factor_));
  double g = 0;
  MPI_Allreduce(&in, &g, 1, MPI_DOUBLE, MPI_MAX, comm_);
  return std::max({s, g, f_.top_velocity.norm()});
}

void Solver::pack_cell_fields(std::vector<double>& eps, std::vector<double>& p,
                              std::vector<double>& u) {
  scatter_velocity();
  const auto& b = grid_.cells();
  const std::size_t n = std::size_t(b.size());
  eps.resize(n), p.resize(n), u.resize(3 * n);
  CellView e(grid_.cell_dm(), eps_, true), pv(grid_.cell_dm(), p_, true);
  std::array<FaceView, 3> uf{FaceView(grid_.face_dm(0), u_loc_[0], true),
                             FaceView(grid_.face_dm(1), u_loc_[1], true),
                             FaceView(grid_.face_dm(2), u_loc_[2], true)};
  std::size_t q = 0;
  for (int k = b.lo[2]; k < b.hi[2]; ++k)
    for (int j = b.lo[1]; j < b.hi[1]; ++j)
      for (int i = b.lo[0]; i < b.hi[0]; ++i, ++q) {
        const Idx c{i, j, k};
        eps[q] = e(c), p[q] = pv(c);
        for (int a = 0; a < 3; ++a) u[3 * q + a] = 0.5 * (uf[a](c) + uf[a](shift(c, a, 1)));
      }
}

double Solver::layer_mean_pressure(int layer) const {
  const auto& b = grid_.cells();
  double s = 0;
  if (layer >= b.lo[2] && layer < b.hi[2]) {
    CellView p(grid_.cell_dm(), p_, true);
    for (int j = b.lo[1]; j < b.hi[1]; ++j)
      for (int i = b.lo[0]; i < b.hi[0]; ++i) s += p(i, j, layer);
  }
  double g = 0;
  MPI_Allreduce(&s, &g, 1, MPI_DOUBLE, MPI_SUM, comm_);
  return g / (double(grid_.n(0)) * grid_.n(1));
}

void Solver::scatter_velocity() {
  for (int c = 0; c < 3; ++c) to_local(grid_.face_dm(c), u_[c], u_loc_[c]);
}

// ---- momentum ---------------------------------------------------------------------------------

double Solver::assemble_momentum(int c, double dt, double relax) {
  const auto& g = grid_;
  const double rho = f_.density, mu = f_.viscosity, dV = g.cell_volume();
  // body force per fluid volume: rho g minus the mean pressure gradient of a periodic axis
  const double Ac = g.area(c), hc = g.h(c), gc = gravity_[c] - grad_p_mean_[c] / rho;
  const bool vanleer = f_.convection == config::Convection::VanLeer;
  const int nc = g.n(c);
  const CellView ev(g.cell_dm(), eps_loc_, true), e0v(g.cell_dm(), eps_old_loc_, true);
  const CellView pv(g.cell_dm(), p_loc_, true);
  const std::array<FaceView, 3> uv{FaceView(g.face_dm(0), u_loc_[0], true),
                                   FaceView(g.face_dm(1), u_loc_[1], true),
                                   FaceView(g.face_dm(2), u_loc_[2], true)};
  const FaceView uoldv(g.face_dm(c), u_old_[c], true);
  const FaceView dvw(g.face_dm(c), d_[c]);
  const FaceView bvw(g.face_dm(c), b_[c]);
  std::optional<CellView> fsrc, beta;
  if (force_loc_[c]) fsrc.emplace(g.cell_dm(), force_loc_[c], true);
  if (beta_loc_) beta.emplace(g.cell_dm(), beta_loc_, true);

  // Flat access in the row loop: the cell fields are ghosted vectors of the cell DM (one
  // layout), u_d a ghosted vector of face DM d, u_old, d and b global vectors of face DM c.
  // A stencil point f + s e_a is the row's offset plus s stride(a) in each layout.
  const Layout& cl = ev.layout();
  const Layout& gl = bvw.layout();
  const std::array<Layout, 3> ul{uv[0].layout(), uv[1].layout(), uv[2].layout()};
  const double *E = ev.flat(), *E0 = e0v.flat(), *P = pv.flat();
  const double* FS = fsrc ? fsrc->flat() : nullptr;
  const double* BT = beta ? beta->flat() : nullptr;
  const std::array<const double*, 3> U{uv[0].flat(), uv[1].flat(), uv[2].flat()};
  const double* UO = uoldv.flat();
  double *B = bvw.flat(), *DW = dvw.flat();
  const std::ptrdiff_t cs[3] = {cl.stride(0), cl.stride(1), cl.stride(2)};
  std::ptrdiff_t us[3][3];
  for (int d = 0; d < 3; ++d)
    for (int a = 0; a < 3; ++a) us[d][a] = ul[d].stride(a);

  // Along direction d, is face/cell index q valid as a stencil point of component c?
  auto valid = [&](int d, const Idx& q) {
    if (g.periodic(d)) return true;
    const int top = d == c ? g.n(d) : g.n(d) - 1;
    return q[d] >= 0 && q[d] <= top;
  };

  // Entries are summed (COO): with 2 cells in a periodic direction both neighbours are the
  // same point, and their coefficients must sum.
  CooAssembly& A = *coo_u_[c];
  A.begin();
  double sum_ap = 0; // unrelaxed diagonal, for the residual normalisation
  const auto& fb = g.faces(c);
  for (int k = fb.lo[2]; k < fb.hi[2]; ++k)
    for (int j = fb.lo[1]; j < fb.hi[1]; ++j)
      for (int i = fb.lo[0]; i < fb.hi[0]; ++i) {
        const Idx f{i, j, k};
        // the row's offsets: f as a cell (the cell above the face along c), as a face of each
        // face DM, and in the global face-c vectors
        const std::ptrdiff_t C = cl.at(i, j, k), G = gl.at(i, j, k);
        const std::ptrdiff_t Fd[3] = {ul[0].at(i, j, k), ul[1].at(i, j, k), ul[2].at(i, j, k)};
        auto e = [&](std::ptrdiff_t o) { return E[C + o]; };
        auto u = [&](int d, std::ptrdiff_t o) { return U[d][Fd[d] + o]; };
        // mass flow through the d-face at cell offset oc (face-d offset of): rho eps_f u A
        auto mflux = [&](int d, std::ptrdiff_t oc, std::ptrdiff_t of) {
          return rho * (0.5 * (e(oc - cs[d]) + e(oc))) * u(d, of) * g.area(d);
        };
        const PetscInt row = A.local(i, j, k);
        const bool boundary = !g.periodic(c) && (f[c] == 0 || f[c] == nc);
        const bool outlet = c == 2 && f[c] == nc && f_.bc[5] == FaceBC::Outlet;
        if (boundary && !outlet) { // known normal velocity (wall, inlet): identity row
          A.add(row, row, 1.0);
          B[G] = u(c, 0);
          DW[G] = 0.0;
          continue;
        }
        PetscInt cols[7];
        double vals[7];
        int nn = 0;
        double ap = 0, b = 0;
        const std::ptrdiff_t m = -cs[c]; // the cell fm below the face along c
        const double ef = outlet ? e(m) : 0.5 * (e(m) + e(0));
        const double ef0 = outlet ? E0[C + m] : 0.5 * (E0[C + m] + E0[C]);
        const double vol = outlet ? 0.5 * dV : dV; // the outlet face has a half control volume
        double sum_nb = 0; // neighbour coefficients that are matrix entries (SIMPLEC)
        auto add_nb = [&](const Idx& q, double a) {
          cols[nn] = A.local(q[0], q[1], q[2]);
          vals[nn++] = -a;
          ap += a;
          sum_nb += a;
        };
        const std::ptrdiff_t sc = us[c][c]; // the next c-face along c
        // -- along c: faces f -+ e_c; CV faces at the cell centres fm and f
        {
          const double Flo = 0.5 * (mflux(c, m, -sc) + mflux(c, 0, 0));
          const double Dlo = e(m) * kFourThirds * mu * Ac / hc;
          add_nb(shift(f, c, -1), Dlo + std::max(Flo, 0.0));
          if (vanleer) {
            if (Flo > 0 && valid(c, shift(f, c, -2)))
              b += Flo * tvd_correction(u(c, -2 * sc), u(c, -sc), u(c, 0));
            else if (Flo < 0 && valid(c, shift(f, c, 1)))
              b += Flo * tvd_correction(u(c, sc), u(c, 0), u(c, -sc));
          }
          if (!outlet) {
            const double Fhi = 0.5 * (mflux(c, 0, 0) + mflux(c, cs[c], sc));
            const double Dhi = e(0) * kFourThirds * mu * Ac / hc;
            add_nb(shift(f, c, 1), Dhi + std::max(-Fhi, 0.0));
            if (vanleer) {
              if (Fhi > 0 && valid(c, shift(f, c, -1)))
                b -= Fhi * tvd_correction(u(c, -sc), u(c, 0), u(c, sc));
              else if (Fhi < 0 && valid(c, shift(f, c, 2)))
                b -= Fhi * tvd_correction(u(c, 2 * sc), u(c, sc), u(c, 0));
            }
          }
        }
        // -- across: directions d != c (the outlet face has no lateral terms: 1-D outflow)
        for (int d = 0; d < 3 && !outlet; ++d) {
          if (d == c) continue;
          const double Ad = g.area(d), hd = g.h(d);
          const std::ptrdiff_t sd = us[c][d]; // the next c-face along d
          for (int side = 0; side < 2; ++side) {
            const int s = side == 0 ? -1 : 1;
            // the CV face on this side: d-faces qa of cell f and qb of cell fm, at index f[d]
            // (+1 if high)
            const std::ptrdiff_t qac = side == 0 ? 0 : cs[d], qaf = side == 0 ? 0 : us[d][d];
            const std::ptrdiff_t qbc = qac - cs[c], qbf = qaf - us[d][c];
            const double F = 0.5 * (mflux(d, qac, qaf) + mflux(d, qbc, qbf));
            const double eedge = 0.25 * (e(0) + e(m) + e(s * cs[d]) + e(m + s * cs[d]));
            const double D = eedge * mu * Ad / hd;
            const double inflow = side == 0 ? std::max(F, 0.0) : std::max(-F, 0.0);
            const Idx nb = shift(f, d, s);
            if (valid(d, nb)) {
              add_nb(nb, D + inflow);
              if (vanleer) {
                // upwind side of this CV face
                const bool from_inside = side == 0 ? F < 0 : F > 0;
                if (from_inside && valid(d, shift(f, d, -s)))
                  b -= s * F * tvd_correction(u(c, -s * sd), u(c, 0), u(c, s * sd));
                else if (!from_inside && valid(d, shift(f, d, 2 * s)))
                  b -= s * F * tvd_correction(u(c, 2 * s * sd), u(c, s * sd), u(c, 0));
              }
              // cross viscous term d/dd (eps mu du_d/dc), deferred (current iterate)
              const double dudc = (u(d, qaf) - u(d, qbf)) / hc;
              b += s * eedge * mu * dudc * Ad;
            } else {
              const FaceBC bc = f_.bc[2 * d + side];
              if (bc == FaceBC::NoSlip || bc == FaceBC::Inlet) {
                const double wall_u = (d == 2 && side == 1) ? f_.top_velocity[c] : 0.0;
                const double a = 2.0 * D + inflow;
                ap += a;
                b += a * wall_u;
              }
              // the normal velocity is zero along a wall, so its tangential derivative is 0
              // (inlet: the jets' x/y variation of w is kept)
              const double dudc = (u(d, qaf) - u(d, qbf)) / hc;
              if (bc == FaceBC::Inlet) b += s * eedge * mu * dudc * Ad;
            }
          }
          // dilatational part d/dc (-2/3 eps mu (du_d/dd)) of the normal stress, deferred
        }
        if (!outlet) {
          double div_hi = 0, div_lo = 0;
          for (int d = 0; d < 3; ++d) {
            if (d == c) continue;
            div_hi += (u(d, us[d][d]) - u(d, 0)) / g.h(d);
            div_lo += (u(d, us[d][d] - us[d][c]) - u(d, -us[d][c])) / g.h(d);
          }
          b += -2.0 / 3.0 * mu * (e(0) * div_hi - e(m) * div_lo) / hc * dV;
        }
        // -- time, pressure, gravity, sources
        const double a0 = rho * ef0 * vol / dt;
        ap += a0;
        b += a0 * UO[G];
        const double pplus = outlet ? outlet_pressure_ : P[C];
        b += ef * (P[C + m] - pplus) * Ac;
        b += ef * rho * gc * vol;
        if (FS) {
          const double fm_ = FS[C + m] / e(m);
          const double fp_ = outlet ? fm_ : FS[C] / e(0);
          b += ef * 0.5 * (fm_ + fp_) * vol;
        }
        if (BT) {
          const double bm = BT[C + m] / (e(m) * e(m));
          const double bp = outlet ? bm : BT[C] / (e(0) * e(0));
          const double drag = ef * ef * 0.5 * (bm + bp) * vol;
          ap += drag;
          if (coupled_) b += drag * UO[G]; // -beta (u - u^n): see force_density()
        }
        sum_ap += ap;
        // -- implicit under-relaxation (Patankar): ap/alpha, b += (1-alpha)/alpha ap u*
        const double apr = ap / relax;
        b += (1.0 - relax) / relax * ap * u(c, 0);
        for (int q = 0; q < nn; ++q) A.add(row, cols[q], vals[q]);
        A.add(row, row, apr);
        B[G] = b;
        // SIMPLE drops the neighbour corrections; SIMPLEC subtracts their coefficients
        DW[G] = ef * Ac / (f_.simple.simplec ? apr - sum_nb : apr);
      }
  A.finish(A_[c]);
  double gsum = 0;
  MPI_Allreduce(&sum_ap, &gsum, 1, MPI_DOUBLE, MPI_SUM, comm_);
  return gsum;
}

// ---- pressure correction ----------------------------------------------------------------------

void Solver::assemble_pressure_correction(bool build_matrix, double dt) {
  const auto& g = grid_;
  const double rho = f_.density, dV = g.cell_volume();
  CellView e(g.cell_dm(), eps_loc_, true), e0(g.cell_dm(), eps_old_loc_, true);
  std::array<FaceView, 3> u{FaceView(g.face_dm(0), u_loc_[0], true),
                            FaceView(g.face_dm(1), u_loc_[1], true),
                            FaceView(g.face_dm(2), u_loc_[2], true)};
  std::array<FaceView, 3> dd{FaceView(g.face_dm(0), d_loc_[0], true),
                             FaceView(g.face_dm(1), d_loc_[1], true),
                             FaceView(g.face_dm(2), d_loc_[2], true)};
  CellView bv(g.cell_dm(), bp_);
  auto epsf = [&](int c, const Idx& q) { return face_voidage(e, c, q); };
  // The pattern is the grid's (every neighbour cell that exists), whatever the values: a face
  // with d = 0 gives a stored zero, so every assembly adds the same entries (COO).
  CooAssembly& M = *coo_p_;
  if (build_matrix) M.begin();
  const auto& cb = g.cells();
  for (int k = cb.lo[2]; k < cb.hi[2]; ++k)
    for (int j = cb.lo[1]; j < cb.hi[1]; ++j)
      for (int i = cb.lo[0]; i < cb.hi[0]; ++i) {
        const Idx P{i, j, k};
        double b = rho * (e0(P) - e(P)) * dV / dt;
        PetscInt cols[6];
        double vals[6];
        int nn = 0;
        double diag = 0;
        for (int c = 0; c < 3; ++c) {
          const double A = g.area(c);
          const Idx lo = P, hi = shift(P, c, 1);
          b += rho * epsf(c, lo) * u[c](lo) * A - rho * epsf(c, hi) * u[c](hi) * A;
          if (!build_matrix) continue;
          const double alo = rho * epsf(c, lo) * A * dd[c](lo);
          const double ahi = rho * epsf(c, hi) * A * dd[c](hi);
          diag += alo;
          if (g.periodic(c) || P[c] > 0) {
            const Idx q = shift(P, c, -1);
            cols[nn] = M.local(q[0], q[1], q[2]);
            vals[nn++] = -alo;
          }
          diag += ahi;
          // P' = 0 beyond the outlet (a periodic z wraps instead)
          if (g.periodic(c) || hi[c] < g.n(c)) {
            cols[nn] = M.local(hi[0], hi[1], hi[2]);
            vals[nn++] = -ahi;
          }
        }
        bv(P) = b;
        if (!build_matrix) continue;
        const PetscInt row = M.local(i, j, k);
        for (int q = 0; q < nn; ++q) M.add(row, cols[q], vals[q]);
        M.add(row, row, diag > 0 ? diag : 1.0); // an isolated cell (all faces closed): P' = 0
      }
  if (build_matrix) M.finish(Ap_);
}

double Solver::continuity_residual(double dt) {
  assemble_pressure_correction(false, dt);
  PetscReal n1;
  PX_CHECK_PETSC(VecNorm(bp_, NORM_1, &n1));
  return n1;
}

void Solver::correct(double relax_p) {
  const auto& g = grid_;
  to_local(g.cell_dm(), pc_, pc_loc_);
  CellView pc(g.cell_dm(), pc_loc_, true);
  for (int c = 0; c < 3; ++c) {
    FaceView u(g.face_dm(c), u_[c]);
    FaceView d(g.face_dm(c), d_[c], true);
    const auto& fb = g.faces(c);
    const bool outlet_c = c == 2 && f_.bc[5] == FaceBC::Outlet;
    for (int k = fb.lo[2]; k < fb.hi[2]; ++k)
      for (int j = fb.lo[1]; j < fb.hi[1]; ++j)
        for (int i = fb.lo[0]; i < fb.hi[0]; ++i) {
          const Idx f{i, j, k};
          const double dv = d(f);
          if (dv == 0) continue;
          const double pplus = (outlet_c && f[2] == g.n(2)) ? 0.0 : pc(f);
          u(f) += dv * (pc(shift(f, c, -1)) - pplus);
        }
  }
  PX_CHECK_PETSC(VecAXPY(p_, relax_p, pc_));
}

// ---- one step ---------------------------------------------------------------------------------

void Solver::set_mixture_density(double rho_mix) {
  mixture_density_ = rho_mix;
  update_mean_pressure_gradient();
}

void Solver::update_mean_pressure_gradient() {
  grad_p_mean_ = f_.mean_pressure_gradient;
  if (f_.weight_gradient)
    for (int a = 0; a < 3; ++a)
      grad_p_mean_[a] = grid_.periodic(a) ? mixture_density_ * gravity_[a] : 0.0;
}

void Solver::apply_timeline(double t) {
  using timeline::Param;
  if (timeline_.any(Param::InletFactor)) inlet_factor_ = timeline_.value(Param::InletFactor, t);
  gravity_ = timeline_.gravity(t);
  update_mean_pressure_gradient();
  // The fluid is incompressible: a new outlet pressure shifts the whole pressure field at once.
  // Shifting the iterate too spares SIMPLE finding a datum jump (1e5 Pa) through its pressure
  // relaxation, which it does not survive; the flow does not depend on the datum.
  const double p_out = timeline_.value(Param::OutletPressure, t);
  if (p_out != outlet_pressure_ && !f_.closed())
    PX_CHECK_PETSC(VecShift(p_, p_out - outlet_pressure_));
  outlet_pressure_ = p_out;
}

void Solver::set_voidage_now(Vec eps) {
  PX_CHECK_PETSC(VecCopy(eps, eps_));
  PX_CHECK_PETSC(VecCopy(eps, eps_old_));
  to_local(grid_.cell_dm(), eps_, eps_loc_);
  to_local(grid_.cell_dm(), eps_old_, eps_old_loc_);
  fill_voidage_ghosts();
  set_boundary_values(); // the inlet faces carry U / eps of this voidage from t = 0 (issue 16)
}

void Solver::set_next_voidage(Vec eps) {
  if (!eps_next_) eps_next_ = create_global(grid_.cell_dm());
  PX_CHECK_PETSC(VecCopy(eps, eps_next_));
}

void Solver::begin_step(double t_new) {
  apply_timeline(t_new); // once per step, before set_boundary_values() sets the inlet velocity
  PX_CHECK_PETSC(VecCopy(eps_, eps_old_));
  if (coupled_) {
    if (eps_next_) PX_CHECK_PETSC(VecCopy(eps_next_, eps_));
    for (int c = 0; c < 3; ++c)
      if (force_[c]) to_local(grid_.cell_dm(), force_[c], force_loc_[c]);
    if (beta_) to_local(grid_.cell_dm(), beta_, beta_loc_);
  } else {
    set_prescribed_voidage(t_new, eps_);
  }
  to_local(grid_.cell_dm(), eps_, eps_loc_);
  to_local(grid_.cell_dm(), eps_old_, eps_old_loc_);
  fill_voidage_ghosts();
  for (int c = 0; c < 3; ++c) PX_CHECK_PETSC(VecCopy(u_[c], u_old_[c]));
  set_boundary_values();
}

std::pair<double, int> Solver::momentum_predictor(double dt, double uscale) {
  // Halos and lagged coefficients of the current iterate, then x, y and z momentum, each
  // component from the same iterate. The residual is measured before each solve.
  scatter_velocity();
  to_local(grid_.cell_dm(), p_, p_loc_);
  if (has_ergun_) {
    update_ergun();
    to_local(grid_.cell_dm(), beta_, beta_loc_);
  }
  double res_num = 0, res_den = 0;
  int kits = 0;
  for (int c = 0; c < 3; ++c) {
    const double sum_ap = assemble_momentum(c, dt, f_.simple.relax_velocity);
    PX_CHECK_PETSC(MatMult(A_[c], u_[c], work_[c]));
    PX_CHECK_PETSC(VecAYPX(work_[c], -1.0, b_[c]));
    PetscReal r;
    PX_CHECK_PETSC(VecNorm(work_[c], NORM_1, &r));
    res_num += r;
    res_den += sum_ap * uscale;
    PX_CHECK_PETSC(KSPSetOperators(kspm_[c], A_[c], A_[c]));
    PX_CHECK_PETSC(KSPSolve(kspm_[c], b_[c], u_[c]));
    KSPConvergedReason why;
    PX_CHECK_PETSC(KSPGetConvergedReason(kspm_[c], &why));
    PetscInt its;
    PX_CHECK_PETSC(KSPGetIterationNumber(kspm_[c], &its));
    kits += int(its);
    if (why < 0 && why != KSP_DIVERGED_ITS)
      fail(fmt::format("the {}-momentum solve failed: KSP {} after {} iterations", "xyz"[c],
                       KSPConvergedReasons[why], its),
           hist_, dt);
  }
  return {res_den > 0 ? res_num / res_den : 0.0, kits};
}

PressureBenchmark Solver::benchmark_pressure(double dt, int repeats) {
  // The first SIMPLE iteration of a step: momentum predictor, then the pressure-correction
  // system, solved `repeats` times from zero with the same operator.
  begin_step(time_ + dt);
  hist_.clear();
  momentum_predictor(dt, velocity_scale());
  scatter_velocity();
  for (int c = 0; c < 3; ++c) to_local(grid_.face_dm(c), d_[c], d_loc_[c]);
  PressureBenchmark r;
  double t0 = MPI_Wtime();
  assemble_pressure_correction(true, dt);
  r.assembly_seconds = MPI_Wtime() - t0;
  PX_CHECK_PETSC(KSPSetOperators(kspp_, Ap_, Ap_));
  std::vector<double> times;
  for (int q = 0; q <= repeats; ++q) {
    PX_CHECK_PETSC(VecSet(pc_, 0.0));
    MPI_Barrier(comm_);
    t0 = MPI_Wtime();
    PX_CHECK_PETSC(KSPSolve(kspp_, bp_, pc_));
    const double t = MPI_Wtime() - t0;
    double tmax = 0;
    MPI_Allreduce(&t, &tmax, 1, MPI_DOUBLE, MPI_MAX, comm_);
    if (q == 0)
      r.first_solve_seconds = tmax; // includes the preconditioner set-up
    else
      times.push_back(tmax);
    KSPConvergedReason why;
    PX_CHECK_PETSC(KSPGetConvergedReason(kspp_, &why));
    PetscInt its;
    PX_CHECK_PETSC(KSPGetIterationNumber(kspp_, &its));
    r.iterations = int(its);
    r.reason = KSPConvergedReasons[why];
  }
  std::sort(times.begin(), times.end());
  r.solve_seconds = times.empty() ? r.first_solve_seconds : times[times.size() / 2];
  OwnedVec w;
  PX_CHECK_PETSC(VecDuplicate(bp_, w.out()));
  PX_CHECK_PETSC(MatMult(Ap_, pc_, w));
  PX_CHECK_PETSC(VecAYPX(w, -1.0, bp_));
  PetscReal rn, bn;
  PX_CHECK_PETSC(VecNorm(w, NORM_2, &rn));
  PX_CHECK_PETSC(VecNorm(bp_, NORM_2, &bn));
  r.true_relative_residual = bn > 0 ? rn / bn : 0.0;
  return r;
}

double Solver::mass_round_off() const {
  // A face's velocity moves by d (p_lo - p_hi) per pressure difference; one ulp of each side's
  // pressure, 2 eps max|p|, is the least change p can take, so each face's mass flow is known
  // to rho A d 2 eps max|p| and each cell's balance (two sides per face) to twice that.
  PetscReal pmax = 0;
  PX_CHECK_PETSC(VecNorm(p_, NORM_INFINITY, &pmax));
  double sum = 0;
  for (int c = 0; c < 3; ++c) {
    PetscReal dn = 0;
    PX_CHECK_PETSC(VecNorm(d_[c], NORM_1, &dn));
    sum += grid_.area(c) * double(dn);
  }
  return 4 * std::numeric_limits<double>::epsilon() * double(pmax) * f_.density * sum;
}

StepReport Solver::step(double dt) {
  const auto& s = f_.simple;
  StepReport rep;
  const double t_new = time_ + dt;
  begin_step(t_new);
  const double in = inflow();
  std::vector<IterationRecord>& hist = hist_;
  hist.clear(); // capacity reserved at construction: no allocation in the time loop
  bool converged = false;
  for (int it = 1; it <= s.max_iterations; ++it) {
    double t0 = MPI_Wtime();
    const double uscale = velocity_scale();
    mref_ = in > 0 ? in : f_.density * uscale * max_cross_section_;
    const auto [mom, kits_m] = momentum_predictor(dt, uscale);
    rep.momentum_ksp_its += kits_m;
    double t1 = MPI_Wtime();
    rep.momentum_seconds += t1 - t0;

    scatter_velocity();
    for (int c = 0; c < 3; ++c) to_local(grid_.face_dm(c), d_[c], d_loc_[c]);
    assemble_pressure_correction(true, dt);
    PetscReal bn;
    PX_CHECK_PETSC(VecNorm(bp_, NORM_1, &bn));
    const double mass = bn / mref_;
    if (!std::isfinite(mom) || !std::isfinite(mass)) {
      hist.push_back({it, mom, mass, 0});
      fail("a residual is not finite (NaN/Inf)", hist, dt);
    }
    if (it == 1 && nsteps_ % f_.pressure.interpolation_refresh == 0) {
      // A fresh pressure KSP (GAMG: new interpolation) on a schedule fixed by the step
      // count, so a run restarted at a multiple of the period builds the same one. A fresh
      // object, not PCReset: GAMG keeps state across PCReset that changes the round-off
      // (measured: 1e-13 Pa after 4 steps), a new KSP is cheap next to the AMG set-up.
      PX_CHECK_PETSC(KSPCreate(comm_, kspp_.out())); // out() destroys the old one first
      setup_ksp(kspp_, f_.pressure, nullptr, true);
    }
    PX_CHECK_PETSC(KSPSetOperators(kspp_, Ap_, Ap_));
    if (f_.pressure.reuse_preconditioner) // a new one at the first iteration of every
      // preconditioner_steps-th step (counted from the run's start, so restarts agree)
      PX_CHECK_PETSC(KSPSetReusePreconditioner(
          kspp_,
          it > 1 || nsteps_ % f_.pressure.preconditioner_steps != 0 ? PETSC_TRUE : PETSC_FALSE));
    PX_CHECK_PETSC(VecSet(pc_, 0.0));
    PX_CHECK_PETSC(KSPSolve(kspp_, bp_, pc_));
    KSPConvergedReason why;
    PX_CHECK_PETSC(KSPGetConvergedReason(kspp_, &why));
    PetscInt its;
    PX_CHECK_PETSC(KSPGetIterationNumber(kspp_, &its));
    rep.pressure_ksp_its += its;
    hist.push_back({it, mom, mass, int(its)});
    if (s.log_iterations)
      Log(comm_).infof("  step {} SIMPLE iteration {}: momentum residual {:.3e}, mass residual "
                       "{:.3e} (round-off floor {:.1e}), momentum KSP {} its, pressure KSP {} its",
                       nsteps_ + 1, it, mom, mass, mass_round_off() / mref_, kits_m, its);
    if (why < 0)
      fail(fmt::format("the pressure-correction solve did not converge: KSP {} after {} "
                       "iterations (for the pressure correction every negative reason is an "
                       "error, DIVERGED_ITS included)",
                       KSPConvergedReasons[why], its),
           hist, dt);
    correct(s.relax_pressure);
    rep.pressure_seconds += MPI_Wtime() - t1;
    rep.iterations = it;
    rep.momentum_residual = mom;
    rep.mass_residual = mass;
    // converged: the momentum residual below its tolerance, and the mass residual below its
    // own or below what the pressure's round-off can leave (a still column
    // with a 1e5 Pa datum: the correction that would remove the rest is below one ulp of p)
    // (the floor's norms only then: every rank has the same mass, mom and it)
    if (it >= s.min_iterations && mom < s.momentum_tolerance &&
        (mass < s.mass_tolerance || mass < kRoundOffMargin * mass_round_off() / mref_)) {
      converged = true;
      break;
    }
  }
  if (!converged)
    fail(fmt::format("SIMPLE did not converge in {} iterations (momentum residual {:.3e} vs "
                     "tolerance {:.1e}, mass residual {:.3e} vs {:.1e})",
                     s.max_iterations, rep.momentum_residual, s.momentum_tolerance,
                     rep.mass_residual, s.mass_tolerance),
         hist, dt);
  scatter_velocity();
  rep.continuity = continuity_residual(dt) / mref_;
  time_ = t_new;
  ++nsteps_;
  return rep;
}

void Solver::fail(const std::string& what, const std::vector<IterationRecord>& hist,
                  double dt) const {
  std::string h;
  const std::size_t from = hist.size() > 12 ? hist.size() - 12 : 0;
  for (std::size_t q = from; q < hist.size(); ++q)
    h += fmt::format("\n    iteration {:4d}: momentum residual {:.3e}, mass residual {:.3e}, "
                     "pressure KSP iterations {}",
                     hist[q].it, hist[q].momentum, hist[q].mass, hist[q].ksp_its);
  throw RuntimeFailure(fmt::format(
      "fluid step {} (t = {:.6g} s, dt = {:.4g} s): {}.\n  residual history (last {} of {} "
      "iterations):{}\n  hint: a smaller time step (run.dt), smaller relaxation factors "
      "(fluid.simple.relax_velocity = {}, relax_pressure = {}), more iterations "
      "(fluid.simple.max_iterations = {}), or looser tolerances; -ksp_monitor shows the "
      "pressure solve",
      nsteps_ + 1, time_ + dt, dt, what, hist.size() - from, hist.size(), h,
      f_.simple.relax_velocity, f_.simple.relax_pressure, f_.simple.max_iterations));
}

} // namespace px::fluid
