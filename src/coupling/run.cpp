/// Coupled time loop of px-hpc: the particle loop of dem::Engine::run (progress, diagnostics.csv,
/// profiles.csv) with the fluid step, fluid_diagnostics.csv, frames and checkpoints in its hook.
#include "px/core/error.hpp"
#include "px/core/log.hpp"
#include "px/coupling/coupled.hpp"
#include "px/io/diagnostics.hpp"
#include "px/io/frames.hpp"
#include "px/io/restart.hpp"
#include "px/io/series.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fmt/format.h>
#include <limits>
#include <memory>
#include <numbers>

namespace px::coupling {

namespace {
/// Watchdog of a coupled run, evaluated after every fluid step (docs/design.md, "Coupling
/// watchdog"): the particle-side and the fluid-side symptoms of an unstable exchange, with a
/// reference scale that no fluidized bed reaches.
///  - U_ref = sqrt(2 g H) + U_in / eps_min: the speed of a particle falling the whole column plus
///    the interstitial inlet speed at the densest packing; E_ref = M U_ref^2 / 2 for the particle
///    mass M. The kinetic energy of the particles may not exceed E_ref (rms speed above U_ref),
///    and may not grow by more than x1.5 per fluid step for 8 fluid steps in a row once above
///    E_ref / 100 (a bed starting from rest accelerates at most linearly: x1.5 per step only in
///    its first few steps, from far below E_ref / 100).
///  - the inlet pressure (relative to the outlet) swings: its change from one fluid step to the
///    next flips sign and grows in magnitude, above rho_f g H + W / A, 6 fluid steps in a row
///    (the odd-even instability of a dense suspension whose relaxation time is below the fluid
///    step: measured x1.15 per fluid step, 1e5 -> 5e6 Pa in 36 fluid steps);
///  - dp_ref = rho_f g H + W / A + dp_Ergun (the fluid column, the bed weight per area, and the
///    Ergun pressure drop of the bed packed at eps_min with the smallest particles at U_in): the
///    inlet pressure, relative to the outlet, may not differ by more than 20 dp_ref.
/// A firing watchdog stops the run with the particle relaxation time against the fluid step,
/// the known cause of this instability, and the setting that avoids it (fluid step <= tau_p/4).
class Watchdog {
public:
  /// particle_mass [kg], solid_volume [m^3]: of all particles at set-up.
  Watchdog(const config::Case& c, double particle_mass, double solid_volume)
      : mass_(particle_mass), solid_volume_(solid_volume) {
    const double g = c.run.gravity.norm(), H = c.domain.size[2];
    fall_ = std::sqrt(2 * g * H), eps_min_ = std::max(0.26, c.coupling.voidage_floor);
    area_ = c.domain.size[0] * c.domain.size[1], rho_ = c.fluid.density;
    dp_ref_ = rho_ * g * H + mass_ * g / area_;
    mu_ = c.fluid.viscosity, d_ = c.smallest_diameter();
    tau_p_ = std::numeric_limits<double>::infinity();
    for (const auto& t : c.types) // Stokes relaxation time of the smallest particle
      tau_p_ = std::min(tau_p_, t.density * t.size.smallest() * t.size.smallest() /
                                    (18 * c.fluid.viscosity));
    dt_ = c.run.dt, dt_fluid_ = c.coupling.dtratio * c.run.dt;
  }
  /// ke: particle kinetic energy [J]; dp: inlet minus outlet pressure [Pa]; inflow: the inlet's
  /// mass flow now [kg/s] (the largest so far sets U_in). Same values on all ranks.
  void check(std::int64_t step, double t, double ke, double dp, double inflow) {
    u_in_ = std::max(u_in_, std::abs(inflow) / (rho_ * area_));
    u_ref_ = fall_ + u_in_ / eps_min_;
    e_ref_ = 0.5 * mass_ * u_ref_ * u_ref_;
    // the packed bed's Ergun pressure drop at U_in (densest packing, smallest particle): the most
    // a bed that is not yet fluidized can take
    const double e = eps_min_, u = u_in_;
    const double bed = solid_volume_ / (area_ * (1 - e));
    const double ergun = (150 * mu_ * u * (1 - e) * (1 - e) / (e * e * e * d_ * d_) +
                          1.75 * rho_ * u * u * (1 - e) / (e * e * e * d_)) *
                         bed;
    const double dp_limit = 20 * (dp_ref_ + ergun);
    std::string what;
    growing_ = (ke > 1.5 * ke_last_ && ke > 0.01 * e_ref_) ? growing_ + 1 : 0;
    ke_last_ = ke;
    // odd-even oscillation: the change of dp from one fluid step to the next flips its sign and
    // grows, above the fluid column plus the bed weight
    const double change = dp - dp_last_;
    swinging_ = (fluid_steps_ >= 2 && change * change_last_ < 0 &&
                 std::abs(change) > std::abs(change_last_) && std::abs(change) > dp_ref_)
                    ? swinging_ + 1
                    : 0;
    dp_last_ = dp, change_last_ = change, ++fluid_steps_;
    if (!std::isfinite(ke) || !std::isfinite(dp))
      what = fmt::format("the particle kinetic energy ({:.4g} J) or the inlet pressure ({:.4g} Pa) "
                         "is not finite",
                         ke, dp);
    else if (ke > e_ref_)
      what = fmt::format("the particle kinetic energy {:.4g} J exceeds {:.4g} J, the energy of "
                         "all particles moving at {:.3g} m/s (free fall over the column plus the "
                         "interstitial inlet speed)",
                         ke, e_ref_, u_ref_);
    else if (growing_ >= 8)
      what = fmt::format("the particle kinetic energy grew by more than x1.5 per fluid step for "
                         "{} fluid steps in a row, to {:.4g} J",
                         growing_, ke);
    else if (swinging_ >= 6)
      what = fmt::format("the inlet pressure swings from one fluid step to the next with a "
                         "growing amplitude ({} fluid steps in a row; now {:.4g} Pa from the "
                         "outlet's, a change of {:.4g} Pa in one fluid step)",
                         swinging_, dp, change);
    else if (std::abs(dp) > dp_limit)
      what = fmt::format("the inlet pressure is {:.4g} Pa from the outlet's, more than 20 x the "
                         "{:.4g} Pa of the fluid column, the bed weight and the packed bed's "
                         "Ergun pressure drop",
                         dp, dp_limit / 20);
    if (what.empty()) return;
    throw RuntimeFailure(fmt::format(
        "coupling watchdog at step {} (t = {:.6g} s): {}. Likely cause: the fluid step dt x "
        "dtratio = {:.3g} s is too long against the particle relaxation time (Stokes, smallest "
        "particle) tau_p = {:.3g} s: in a dense suspension the exchange of drag and pressure "
        "then overshoots and amplifies from one fluid step to the next. {}",
        step, t, what, dt_fluid_, tau_p_, safe_setting()));
  }

  /// The fluid step <= tau_p / 4 (measured on a bed at solid fraction 0.45: tau_p / 4.5 stable,
  /// tau_p / 2.25 and longer unstable; cases/tests/stiff-suspension.toml), as a setting.
  std::string safe_setting() const {
    const double want = tau_p_ / 4;
    if (dt_fluid_ <= want)
      return "The fluid step is within tau_p / 4 already: look at the "
             "voidage floor and the drag law of the dense regions";
    const double r = std::floor(want / dt_);
    if (r >= 1)
      return fmt::format("Use a fluid step <= tau_p / 4 = {:.3g} s: coupling.dtratio <= {:.0f}",
                         want, r);
    return fmt::format("Use a fluid step <= tau_p / 4 = {:.3g} s: coupling.dtratio = 1 and "
                       "run.dt <= {:.3g} s",
                       want, want);
  }
  bool fluid_step_long() const { return dt_fluid_ > tau_p_ / 4; }
  double tau_p() const { return tau_p_; }

private:
  double mass_ = 0, solid_volume_ = 0;
  double fall_ = 0, eps_min_ = 1, area_ = 1, rho_ = 1, u_in_ = 0, mu_ = 0, d_ = 1;
  double u_ref_ = 0, e_ref_ = 0, dp_ref_ = 0, tau_p_ = 0, dt_ = 0, dt_fluid_ = 0, ke_last_ = 0;
  double dp_last_ = 0, change_last_ = 0;
  int growing_ = 0, swinging_ = 0;
  std::int64_t fluid_steps_ = 0;
};

double kinetic_energy(MPI_Comm comm, const dem::ParticleStore& p) {
  double loc = 0, glob = 0;
  for (std::size_t i = 0; i < p.n_owned; ++i)
    loc += 0.5 * p.mass[i] * p.v[i].squaredNorm() + 0.5 / p.inv_inertia[i] * p.w[i].squaredNorm();
  MPI_Allreduce(&loc, &glob, 1, MPI_DOUBLE, MPI_SUM, comm);
  return glob;
}
} // namespace

fluid::RunOutcome run_coupled_case(MPI_Comm comm, const config::Case& c,
                                   const std::string& restart) {
  Log log(comm);
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  CoupledSolver cs(comm, c);
  if (restart.empty()) {
    cs.setup();
  } else {
    const auto r = io::open_restart(comm, c, restart);
    const bool exact = cs.restore(*r);
    log.infof("restart: {} at step {} (t = {:.9g} s, fluid step {}), written by {} rank(s): {}",
              r->path(), cs.engine().step_index(), cs.engine().time(), cs.fluid_steps(),
              r->attr_int("ranks"),
              exact ? "same layout (the run continues bit for bit)"
                    : "other layout (the run continues to round-off)");
  }
  dem::Engine& engine = cs.engine();
  fluid::Solver& s = cs.fluid();
  const auto& g = s.grid();
  const auto& k = c.coupling;
  const double dtf = k.dtratio * c.run.dt;
  log.infof("coupled: {} particles, fluid {} x {} x {} cells, voidage cells of {} x {} x {} fluid "
            "cells ({}), drag {}, dt {:.4g} s, fluid dt {:.4g} s (dtratio {})",
            engine.global_count(), g.n(0), g.n(1), g.n(2), k.voidage_ratio[0], k.voidage_ratio[1],
            k.voidage_ratio[2], config::name(k.voidage_method), config::name(k.drag.law), c.run.dt,
            dtf, k.dtratio);
  const std::int64_t first = engine.step_index();
  // fluid_diagnostics.csv: one row per fluid step that falls on a diagnostics step;
  // voidage_layers.csv: the mean fluid voidage of each cell layer, at the same rows
  io::Series csv(comm, c.output.directory + "/fluid_diagnostics.csv", first,
                 "step,time,fluid_step,simple_iterations,momentum_residual,mass_residual,"
                 "continuity,pressure_ksp_its,p_bottom,p_top,p_inlet,inflow,pressure_drop,"
                 "min_voidage,clipped_cells,drag_impulse_x,drag_impulse_y,drag_impulse_z,"
                 "fluid_momentum_z");
  std::string header = "step,time";
  for (int layer = 0; layer < g.n(2); ++layer)
    header += fmt::format(",z{:.6g}", (layer + 0.5) * g.h(2));
  io::Series vcsv(comm, c.output.directory + "/voidage_layers.csv", first, header);
  // probes.csv: every output.probe_every particle steps, the pressure of the last fluid step
  io::ProbeSeries probes(comm, c, first, s);
  const std::int64_t diag_every = c.output.diagnostics_every > 0
                                      ? c.output.diagnostics_every
                                      : std::max<std::int64_t>(1, c.run.steps / 100);
  std::unique_ptr<io::FrameWriter> frames;
  if (c.output.frames_every > 0) {
    frames = std::make_unique<io::FrameWriter>(comm, c, &engine.particles());
    frames->resume(first > 0 ? first : -1);
    if (first == 0) frames->write(0, 0.0, &engine.particles(), &s);
  }
  io::CheckpointClock clock(comm, c.output, first);
  std::int64_t last_checkpoint = first;
  auto checkpoint = [&] {
    engine.flush_series(); // the rows up to this step are on disk before the checkpoint is
    csv.flush(), vcsv.flush(), probes.flush();
    const auto info = io::write_checkpoint(comm, c, engine.decomposition(), engine.step_index(),
                                           engine.time(), &engine, &s);
    log.infof("checkpoint: {} ({:.3g} MB, {:.3f} s)", info.path, double(info.bytes) / 1e6,
              info.seconds);
    last_checkpoint = engine.step_index();
    clock.reset();
  };
  int stopped = 0;
  long simple_total = 0, fluid_steps = 0;
  // pressure_drop: inlet face to the outlet pressure, or to the top layer of a closed column
  const bool outlet = c.fluid.bc[5] == config::FaceBC::Outlet;
  double solid[2] = {0, 0}; // particle mass [kg] and volume [m^3]
  for (std::size_t i = 0; i < engine.particles().n_owned; ++i) {
    const double r = engine.particles().radius[i];
    solid[0] += engine.particles().mass[i], solid[1] += 4.0 / 3.0 * std::numbers::pi * r * r * r;
  }
  MPI_Allreduce(MPI_IN_PLACE, solid, 2, MPI_DOUBLE, MPI_SUM, comm);
  Watchdog watchdog(c, solid[0], solid[1]);
  if (watchdog.fluid_step_long())
    log.warnf("the fluid step {:.3g} s is longer than tau_p / 4 = {:.3g} s (Stokes relaxation time "
              "of the smallest particle): a dense region may turn unstable, which the coupling "
              "watchdog stops. {}",
              dtf, watchdog.tau_p() / 4, watchdog.safe_setting());
  const double t0 = MPI_Wtime();
  engine.run(c.run.steps - first, [&] {
    const std::int64_t q = engine.step_index();
    if (q % k.dtratio == 0) {
      cs.fluid_step();
      // collective, every fluid step: the watchdog's inputs, reused by the diagnostics row
      const double pin = cs.inlet_pressure(), inflow = s.inflow();
      const double pt = s.layer_mean_pressure(g.n(2) - 1);
      watchdog.check(q, engine.time(), kinetic_energy(comm, engine.particles()),
                     pin - (outlet ? s.outlet_pressure() : pt), inflow);
      const auto& rep = cs.last_exchange();
      simple_total += rep.fluid.iterations, ++fluid_steps;
      if (q % diag_every == 0 || q == c.run.steps) {
        const double pb = s.layer_mean_pressure(0);
        const std::vector<double> eps = cs.layer_voidage();
        std::string layers = fmt::format("{},{:.9g}", q, engine.time());
        for (double e : eps) layers += fmt::format(",{:.8g}", e);
        vcsv.row("{}", layers);
        const Vec3 mom = cs.fluid_momentum();
        csv.row("{},{:.9g},{},{},{:.6e},{:.6e},{:.6e},{},{:.10g},{:.10g},{:.10g},{:.6e},{:.10g},"
                "{:.6g},{},{:.9e},{:.9e},{:.9e},{:.9e}",
                q, engine.time(), s.step_count(), rep.fluid.iterations, rep.fluid.momentum_residual,
                rep.fluid.mass_residual, rep.fluid.continuity, rep.fluid.pressure_ksp_its, pb, pt,
                pin, inflow, pin - (outlet ? s.outlet_pressure() : pt), rep.voidage.min_eps,
                rep.voidage.clipped, rep.drag_impulse[0], rep.drag_impulse[1], rep.drag_impulse[2],
                mom[2]);
      }
    }
    if (q % c.output.probe_every == 0) probes.sample(q, engine.time(), s);
    if (frames && q % c.output.frames_every == 0)
      frames->write(q, engine.time(), &engine.particles(), &s);
    const auto due = clock.poll(q);
    if (due.write) checkpoint();
    if (due.stop) stopped = due.signal;
    return !due.stop;
  });
  fluid::RunOutcome out;
  out.stop_signal = stopped;
  out.loop_seconds = MPI_Wtime() - t0;
  csv.flush(), vcsv.flush(), probes.flush();
  if (stopped) {
    log.warnf("stopped on signal {} after step {}: continue with --restart {}", stopped,
              engine.step_index(),
              io::checkpoint_path(c.output.directory + "/checkpoints", engine.step_index()));
    return out;
  }
  if (c.output.checkpoint_at_end && last_checkpoint != engine.step_index()) checkpoint();
  const double steps = double(c.run.steps - first);
  const double dem_loop = engine.loop_seconds(); // particle steps only (the hook excluded)
  const auto& ct = cs.timers();                  // rank 0's own times, like the engine's loop time
  log.infof("done: {} particle steps and {} fluid steps of {} particles in {:.3f} s: {:.4g} "
            "particle-steps/s, {:.2f} SIMPLE iterations per fluid step",
            c.run.steps - first, fluid_steps, engine.global_count(), out.loop_seconds,
            out.loop_seconds > 0 ? steps * double(engine.global_count()) / out.loop_seconds : 0.0,
            fluid_steps ? double(simple_total) / double(fluid_steps) : 0.0);
  log.infof("cost split (rank 0): particles (DEM + fluid forces) {:.3f} s, voidage and "
            "exchange {:.3f} s, fluid {:.3f} s, other (output, diagnostics) {:.3f} s",
            dem_loop, ct.get(Phase::Voidage), ct.get(Phase::Fluid),
            out.loop_seconds - dem_loop - ct.get(Phase::Voidage) - ct.get(Phase::Fluid));
  log.info("time per particle phase (max/mean over ranks shows load imbalance):\n" +
           engine.timers().report(comm, dem_loop));
  if (frames)
    log.infof("frames: {} HDF5 frames in {}/frames ({:.3f} s); open {}/{}.xdmf in ParaView (File > "
              "Open, reader 'Xdmf3 Reader S')",
              frames->frames(), c.output.directory, frames->seconds(),
              std::filesystem::absolute(c.output.directory).string(), c.name);
  if (c.output.final_state) engine.write_state_csv(c.output.directory + "/final_particles.csv");
  log.infof("output written to {}/ (diagnostics.csv, fluid_diagnostics.csv{})",
            std::filesystem::absolute(c.output.directory).string(),
            c.output.final_state ? ", final_particles.csv" : "");
  return out;
}

} // namespace px::coupling
