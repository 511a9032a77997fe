#include "px/run/driver.hpp"

#include "px/core/error.hpp"
#include "px/core/log.hpp"
#include "px/coupling/coupled.hpp"
#include "px/coupling/watchdog.hpp"
#include "px/dem/engine.hpp"
#include "px/fluid/solver.hpp"
#include "px/grid/decomposition.hpp"
#include "px/io/bubbles.hpp"
#include "px/io/diagnostics.hpp"
#include "px/io/frames.hpp"
#include "px/io/restart.hpp"
#include "px/io/series.hpp"
#include "px/run/balance.hpp"

#include <filesystem>
#include <fmt/format.h>
#include <numbers>
#include <optional>

namespace px::run {

Kind kind_of(const config::Case& c) {
  if (c.coupling.enabled) return Kind::Coupled;
  if (c.fluid.enabled) return Kind::Fluid;
  return Kind::Particles;
}

/// A fluid-only case: the decomposition and the solver on it.
struct Driver::FluidOnly {
  grid::Decomposition dec;
  fluid::Solver solver;
  FluidOnly(MPI_Comm comm, const config::Case& c)
      : dec(comm, c.domain, c.ranks, 0.0), solver(comm, c, dec) {} // no particles: no ghosts
};

Driver::Driver(MPI_Comm comm, const config::Case& c, bool quiet)
    : comm_(comm), c_(c), quiet_(quiet), kind_(kind_of(c)) {}

Driver::~Driver() = default;

std::int64_t Driver::step_index() const {
  return engine_ ? engine_->step_index() : fluid_ ? fluid_->step_count() : 0;
}

double Driver::time() const {
  return engine_ ? engine_->time() : fluid_ ? fluid_->time() : 0.0;
}

void Driver::start(const std::string& restart) {
  Log log(comm_, quiet_);
  io::prepare_output_folder(comm_, c_.output.directory, true); // created, and writable
  restarted_ = !restart.empty();
  std::unique_ptr<io::CheckpointReader> r;
  if (restarted_) r = io::open_restart(comm_, c_, restart);
  switch (kind_) {
  case Kind::Particles: {
    own_engine_ = std::make_unique<dem::Engine>(comm_, c_, quiet_);
    engine_ = own_engine_.get();
    if (!r) {
      engine_->setup();
      break;
    }
    const bool exact = exact_ = engine_->restore(*r);
    log.infof("restart: {} at step {} (t = {:.9g} s), written by {} rank(s): {}", r->path(),
              engine_->step_index(), engine_->time(), r->attr_int("ranks"),
              exact ? "same layout, storage order, lists and ghosts read back (the run continues "
                      "bit for bit)"
                    : "other layout, particles sent to their owners, lists rebuilt, contact "
                      "history matched by particle ids");
    break;
  }
  case Kind::Fluid: {
    own_fluid_ = std::make_unique<FluidOnly>(comm_, c_);
    fluid_ = &own_fluid_->solver;
    if (!r) {
      fluid_->initialize();
    } else {
      fluid_->restore(*r);
      log.infof("restart: {} at step {} (t = {:.9g} s), written by {} rank(s)", r->path(),
                fluid_->step_count(), fluid_->time(), r->attr_int("ranks"));
      if (fluid_->step_count() % c_.fluid.pressure.interpolation_refresh != 0)
        log.warnf("restart at step {}, not a multiple of fluid.pressure.interpolation_refresh = "
                  "{}: the first preconditioner is built afresh, so the continuation matches an "
                  "uninterrupted run to the solver tolerances, not bit for bit",
                  fluid_->step_count(), c_.fluid.pressure.interpolation_refresh);
    }
    const auto& g = fluid_->grid();
    const auto& P = own_fluid_->dec.procs();
    log.infof("fluid: {} x {} x {} cells ({} in all) on {} x {} x {} blocks; pressure KSP {}",
              g.n(0), g.n(1), g.n(2), long(g.n(0)) * g.n(1) * g.n(2), P[0], P[1], P[2],
              c_.fluid.pressure.ksp_type + " + " + c_.fluid.pressure.pc_type);
    break;
  }
  case Kind::Coupled: {
    coupled_ = std::make_unique<coupling::CoupledSolver>(comm_, c_, quiet_);
    if (!r) {
      coupled_->setup();
    } else {
      const bool exact = exact_ = coupled_->restore(*r);
      log.infof("restart: {} at step {} (t = {:.9g} s, fluid step {}), written by {} rank(s): {}",
                r->path(), coupled_->engine().step_index(), coupled_->engine().time(),
                coupled_->fluid_steps(), r->attr_int("ranks"),
                exact ? "same layout (the run continues bit for bit)"
                      : "other layout (the run continues to round-off)");
    }
    engine_ = &coupled_->engine();
    fluid_ = &coupled_->fluid();
    const auto& g = fluid_->grid();
    const auto& k = c_.coupling;
    log.infof("coupled: {} particles, fluid {} x {} x {} cells, voidage cells of {} x {} x {} "
              "fluid cells ({}), drag {}, dt {:.4g} s, fluid dt {:.4g} s (dtratio {})",
              engine_->global_count(), g.n(0), g.n(1), g.n(2), k.voidage_ratio[0],
              k.voidage_ratio[1], k.voidage_ratio[2], config::name(k.voidage_method),
              config::name(k.drag.law), c_.run.dt, k.dtratio * c_.run.dt, k.dtratio);
    break;
  }
  }
}

Outcome Driver::run(const std::function<bool(const StepEvent&)>& observer, std::int64_t last) {
  if (!engine_ && !fluid_) throw std::logic_error("run::Driver::run before start()");
  Log log(comm_, quiet_);
  const config::Output& o = c_.output;
  const std::int64_t n = last >= 0 ? last : c_.run.steps;
  const std::int64_t first = step_index(), todo = n - first;
  const std::int64_t every =
      o.progress_every > 0 ? o.progress_every : std::max<std::int64_t>(1, todo / 20);
  // rows at multiples of the absolute step, so a restarted run writes the same rows
  const std::int64_t diag_every =
      o.diagnostics_every > 0 ? o.diagnostics_every : std::max<std::int64_t>(1, c_.run.steps / 100);
  // the fluid-step schedule, decided once
  const std::int64_t fluid_every = kind_ == Kind::Coupled ? c_.coupling.dtratio : 1;
  const bool continued = restarted_ || ran_;
  ran_ = true;

  // ---- the outputs this case asks for ----------------------------------------------------------
  std::optional<io::ParticleSeries> particle_rows; // diagnostics.csv, profiles.csv
  if (engine_) {
    particle_rows.emplace(comm_, c_, engine_->decomposition(), continued ? first : 0);
    if (!particle_rows->resumed()) particle_rows->row(*engine_); // a restart has its row already
  }
  std::optional<io::Series> fluid_rows, layer_rows; // fluid_diagnostics.csv, voidage_layers.csv
  if (kind_ == Kind::Fluid)
    fluid_rows.emplace(comm_, o.directory + "/fluid_diagnostics.csv", first,
                       "step,time,simple_iterations,momentum_residual,mass_residual,continuity,"
                       "pressure_ksp_its,momentum_ksp_its,pressure_seconds,momentum_seconds,"
                       "p_bottom,p_top,inflow,pressure_drop");
  if (kind_ == Kind::Coupled) {
    fluid_rows.emplace(comm_, o.directory + "/fluid_diagnostics.csv", first,
                       "step,time,fluid_step,simple_iterations,momentum_residual,mass_residual,"
                       "continuity,pressure_ksp_its,p_bottom,p_top,p_inlet,inflow,pressure_drop,"
                       "min_voidage,clipped_cells,drag_impulse_x,drag_impulse_y,drag_impulse_z,"
                       "fluid_momentum_z");
    std::string header = "step,time";
    for (int layer = 0; layer < fluid_->grid().n(2); ++layer)
      header += fmt::format(",z{:.6g}", (layer + 0.5) * fluid_->grid().h(2));
    layer_rows.emplace(comm_, o.directory + "/voidage_layers.csv", first, header);
  }
  // probes.csv: the first step, then every output.probe_every steps (config refuses probes in a
  // case without a fluid)
  std::optional<io::ProbeSeries> probes;
  if (fluid_) probes.emplace(comm_, c_, first, *fluid_);
  // bubbles.csv, bubble_stats.csv: the first step (unless a restart kept it), then every
  // output.bubbles.every steps
  std::optional<io::BubbleSeries> bubbles;
  if (fluid_ && o.bubbles.enabled) {
    bubbles.emplace(comm_, c_, fluid_->grid().cell_dm(), first);
    if (first == 0) bubbles->sample(first, time(), fluid_->voidage());
  }
  const dem::ParticleStore* particles = engine_ ? &engine_->particles() : nullptr;
  std::unique_ptr<io::FrameWriter> frames;
  if (o.frames_every > 0) {
    frames = std::make_unique<io::FrameWriter>(comm_, c_, particles);
    frames->resume(first > 0 ? first : -1); // from step 0: an earlier run's frames go
    if (first == 0) frames->write(0, time(), particles, fluid_);
  }
  auto flush = [&] { // the rows so far on disk (before every checkpoint, and at the end)
    if (particle_rows) particle_rows->flush();
    if (fluid_rows) fluid_rows->flush();
    if (layer_rows) layer_rows->flush();
    if (probes) probes->flush();
    if (bubbles) bubbles->flush();
  };
  io::CheckpointClock clock(comm_, o, first);
  std::int64_t last_checkpoint = first;
  const grid::Decomposition& dec = engine_ ? engine_->decomposition() : own_fluid_->dec;
  auto checkpoint = [&] {
    flush();
    const auto info = io::write_checkpoint(comm_, c_, dec, step_index(), time(), engine_, fluid_);
    log.infof("checkpoint: {} ({:.3g} MB, {:.3f} s)", info.path, double(info.bytes) / 1e6,
              info.seconds);
    last_checkpoint = step_index();
    clock.reset();
  };

  // ---- the coupling watchdog -------------------------------------------------------------------
  std::optional<coupling::Watchdog> watchdog;
  const bool outlet = c_.fluid.bc[5] == config::FaceBC::Outlet;
  if (kind_ == Kind::Coupled) {
    double solid[2] = {0, 0}; // particle mass [kg] and volume [m^3]
    for (std::size_t i = 0; i < particles->n_owned; ++i) {
      const double r = particles->radius[i];
      solid[0] += particles->mass[i], solid[1] += 4.0 / 3.0 * std::numbers::pi * r * r * r;
    }
    MPI_Allreduce(MPI_IN_PLACE, solid, 2, MPI_DOUBLE, MPI_SUM, comm_);
    watchdog.emplace(c_, solid[0], solid[1], coupling::kinetic_energy(comm_, *particles));
    if (watchdog->fluid_step_long())
      log.warnf("the fluid step {:.3g} s is longer than tau_p / 4 = {:.3g} s (Stokes relaxation "
                "time of the smallest particle): a dense region may turn unstable, which the "
                "coupling watchdog stops. {}",
                c_.coupling.dtratio * c_.run.dt, watchdog->tau_p() / 4, watchdog->safe_setting());
  }

  // ---- the loop --------------------------------------------------------------------------------
  Outcome out;
  const double t0 = MPI_Wtime();
  double output_seconds = 0, particle_seconds = 0;
  long simple_total = 0, pressure_its_total = 0, fluid_steps = 0;
  bool stop = false;
  std::int64_t q = first;
  // ---- the load balance ([parallel] balance) ----------------------------------------------------
  // checked every balance.every steps (in a coupled run at the next fluid step, so the fields and
  // particles are continued from a fluid step); the cell cost is measured over the loop so far
  const config::Balance& bal = c_.balance;
  bool balance_due = false;
  double particle_steps_owned = 0; // sum over steps of the owned particles (this rank)
  double pair_steps = 0;           // sum over steps of the contact-list pairs (this rank)
  const double contacts0 = engine_ ? engine_->timers().get(Phase::Contacts) : 0.0;
  std::vector<double> weights; // per owned particle at a check, scratch
  // The load of the particles and cells now, in units of a particle step without its contacts
  // (alpha = (particle seconds - contact seconds) per particle-step): pair cost = contact
  // seconds per pair-step / alpha, cell cost = (fluid seconds per cell-step) / alpha, all summed
  // over the ranks since this run() began (or 1 / balance_weight for the cells).
  auto balance = [&](std::int64_t steps_done) -> Load {
    const auto& P = engine_->particles();
    double cells = 1;
    for (int a = 0; a < 3; ++a) cells *= double(dec.ranges()[a][std::size_t(dec.coord()[a])]);
    double fluid_seconds = 0;
    if (coupled_) {
      const auto& ct = coupled_->timers();
      fluid_seconds = ct.get(Phase::Voidage) + ct.get(Phase::Fluid);
    }
    const double contact_seconds = engine_->timers().get(Phase::Contacts) - contacts0;
    double loc[6] = {particle_seconds - contact_seconds, particle_steps_owned, fluid_seconds,
                     double(steps_done) * cells,         contact_seconds,      pair_steps},
           g[6];
    MPI_Allreduce(loc, g, 6, MPI_DOUBLE, MPI_SUM, comm_);
    const double alpha = g[0] > 0 && g[1] > 0 ? g[0] / g[1] : 0.0;
    double cell_cost = 0; // a DEM run's cells cost nothing
    if (coupled_ && bal.weight > 0)
      cell_cost = 1.0 / bal.weight;
    else if (coupled_)
      cell_cost = alpha > 0 && g[3] > 0 ? (g[2] / g[3]) / alpha : 0.0;
    const double pair_cost = alpha > 0 && g[5] > 0 ? (g[4] / g[5]) / alpha : 0.0;
    const auto& pairs = engine_->lists().contacts;
    pair_weights(pairs.i, pairs.j, P.n_owned, pair_cost, weights);
    return assess_load(dec, std::span<const Vec3>(P.x.data(), P.n_owned), weights, cell_cost,
                       pair_cost, engine_->ghost_cutoff(), fluid_ ? 2 : 1);
  };

  while (q < n && !stop) {
    ++q;
    if (engine_) {
      const double a = MPI_Wtime();
      engine_->step();
      particle_seconds += MPI_Wtime() - a;
      if (bal.enabled) {
        particle_steps_owned += double(engine_->particles().n_owned);
        pair_steps += double(engine_->lists().contacts.size());
      }
    }
    const bool fluid_now = fluid_ && q % fluid_every == 0;
    fluid::StepReport rep;
    double p_in = 0, inflow = 0;
    if (fluid_now) {
      if (kind_ == Kind::Fluid) {
        rep = fluid_->step(c_.run.dt);
      } else {
        coupled_->fluid_step();
        rep = coupled_->last_exchange().fluid;
        // collective, every fluid step: the watchdog's inputs, reused by the diagnostics row
        p_in = coupled_->inlet_pressure(), inflow = fluid_->inflow();
        const double pt = fluid_->layer_mean_pressure(fluid_->grid().n(2) - 1);
        watchdog->check(q, time(), coupling::kinetic_energy(comm_, *particles),
                        p_in - (outlet ? fluid_->outlet_pressure() : pt), inflow);
      }
      simple_total += rep.iterations, pressure_its_total += rep.pressure_ksp_its, ++fluid_steps;
    }
    const double o0 = MPI_Wtime();
    // The rows of this step come before a checkpoint at it, so the checkpoint's rows are on disk
    // and a restart continues with the next row.
    const bool record = q % diag_every == 0 || q == n;
    if (record && engine_) {
      ScopedPhase s(engine_->timers(), Phase::Diagnostics);
      particle_rows->row(*engine_);
    }
    if (record && kind_ == Kind::Fluid) {
      const double pb = fluid_->layer_mean_pressure(0);
      const double pt = fluid_->layer_mean_pressure(fluid_->grid().n(2) - 1);
      // A fluid-only run has no bed: the pressure drop is bottom minus top.
      fluid_rows->row("{},{:.9g},{},{:.6e},{:.6e},{:.6e},{},{},{:.6e},{:.6e},{:.10g},{:.10g},"
                      "{:.6e},{:.10g}",
                      q, time(), rep.iterations, rep.momentum_residual, rep.mass_residual,
                      rep.continuity, rep.pressure_ksp_its, rep.momentum_ksp_its,
                      rep.pressure_seconds, rep.momentum_seconds, pb, pt, fluid_->inflow(),
                      pb - pt);
    }
    if (record && kind_ == Kind::Coupled && fluid_now) {
      const double pb = fluid_->layer_mean_pressure(0);
      const double pt = fluid_->layer_mean_pressure(fluid_->grid().n(2) - 1);
      std::string layers = fmt::format("{},{:.9g}", q, time());
      for (double e : coupled_->layer_voidage()) layers += fmt::format(",{:.8g}", e);
      layer_rows->row("{}", layers);
      const auto& x = coupled_->last_exchange();
      const Vec3 mom = coupled_->fluid_momentum();
      fluid_rows->row("{},{:.9g},{},{},{:.6e},{:.6e},{:.6e},{},{:.10g},{:.10g},{:.10g},{:.6e},"
                      "{:.10g},{:.6g},{},{:.9e},{:.9e},{:.9e},{:.9e}",
                      q, time(), fluid_->step_count(), rep.iterations, rep.momentum_residual,
                      rep.mass_residual, rep.continuity, rep.pressure_ksp_its, pb, pt, p_in, inflow,
                      p_in - (outlet ? fluid_->outlet_pressure() : pt), x.voidage.min_eps,
                      x.voidage.clipped, x.drag_impulse[0], x.drag_impulse[1], x.drag_impulse[2],
                      mom[2]);
    }
    if (probes && q % o.probe_every == 0) probes->sample(q, time(), *fluid_);
    if (bubbles && q % o.bubbles.every == 0) bubbles->sample(q, time(), fluid_->voidage());
    if (frames && q % o.frames_every == 0) frames->write(q, time(), particles, fluid_);
    if (observer && !observer({q, time(), fluid_now})) stop = true;
    const auto due = clock.poll(q);
    if (due.write) checkpoint();
    if (due.stop) out.stop_signal = due.signal, stop = true;
    if (bal.enabled && q % bal.every == 0) balance_due = true;
    if (balance_due && !stop && q < n && (kind_ != Kind::Coupled || fluid_now)) {
      balance_due = false;
      const Load L = balance(q - first); // collective
      const bool go = L.imbalance > bal.threshold && L.predicted < L.imbalance - 0.02;
      log.infof("step {}: {}{}", q, L.describe(), go ? ": rebalancing" : "");
      if (go) {
        if (last_checkpoint != q) checkpoint();
        out.rebalance = L.ranges;
        out.checkpoint = io::checkpoint_path(o.directory + "/checkpoints", q);
        stop = true;
      }
    }
    output_seconds += MPI_Wtime() - o0;
    const std::int64_t k = q - first;
    if (k % every == 0 || q == n || stop) {
      const double el = MPI_Wtime() - t0, sps = double(k) / el;
      if (kind_ == Kind::Fluid) {
        const double pb = fluid_->layer_mean_pressure(0); // collective: every rank
        const double pt = fluid_->layer_mean_pressure(fluid_->grid().n(2) - 1);
        log.infof("step {:>7} t {:.5g} s: SIMPLE {} its, momentum res {:.2e}, mass res {:.2e}, "
                  "continuity {:.2e}, pressure KSP {} its ({:.3f} s), p_bottom - p_top {:.6g} Pa",
                  q, time(), rep.iterations, rep.momentum_residual, rep.mass_residual,
                  rep.continuity, rep.pressure_ksp_its, rep.pressure_seconds, pb - pt);
      } else {
        log.infof("step {:>9}/{} ({:5.1f}%)  t = {:.6g} s  {:.0f} steps/s  {:.3g} "
                  "particle-steps/s  ETA {:.1f} s",
                  q, n, 100.0 * double(k) / double(todo), time(), sps,
                  sps * double(engine_->global_count()), double(n - q) / sps);
      }
    }
  }
  out.steps = q - first;
  out.loop_seconds = MPI_Wtime() - t0 - output_seconds;
  flush();
  if (!out.rebalance[0].empty()) return out; // run_case continues on the new ranges
  if (out.stop_signal) {
    log.warnf("stopped on signal {} after step {}: continue with --restart {}", out.stop_signal, q,
              io::checkpoint_path(o.directory + "/checkpoints", q));
    return out;
  }
  if (o.checkpoint_at_end && last_checkpoint != q) checkpoint();

  // ---- the summary -----------------------------------------------------------------------------
  const double loop = out.loop_seconds, steps = double(out.steps);
  const std::string dir = std::filesystem::absolute(o.directory).string();
  if (frames)
    log.infof("frames: {} HDF5 frames in {}/frames ({:.3f} s, HDF5 I/O mode {}); open {}/{}.xdmf "
              "in ParaView (File > Open, reader 'Xdmf3 Reader S')",
              frames->frames(), o.directory, frames->seconds(), frames->io_mode(), dir, c_.name);
  if (kind_ == Kind::Particles) {
    const auto s = engine_->stats();
    const auto k = engine_->counters();
    log.infof("done: {} steps of {} particles in {:.3f} s loop time: {:.4g} particle-steps/s",
              out.steps, engine_->global_count(), loop,
              loop > 0 ? steps * double(engine_->global_count()) / loop : 0.0);
    const double np = double(std::max<std::int64_t>(1, s.n));
    log.infof("final: KE {:.6g} J (translational {:.6g} J/particle, rotational {:.6g} "
              "J/particle), contacts/particle {:.4f}, top centre {:.6g} m, top (z + r) {:.6g} m, "
              "largest overlap {:.4g} d, neighbour rebuilds {}, migrations {}",
              s.ke_trans + s.ke_rot, s.ke_trans / np, s.ke_rot / np, 2 * s.contacts / np,
              s.top_centre, s.top, s.max_overlap, k.rebuilds, k.migrations);
    log.info("time per phase (max/mean over ranks shows load imbalance):\n" +
             engine_->timers().report(comm_, loop));
  } else if (kind_ == Kind::Fluid) {
    log.infof("done: {} fluid steps in {:.3f} s: {:.2f} SIMPLE iterations and {:.1f} pressure KSP "
              "iterations per step",
              out.steps, loop, fluid_steps ? double(simple_total) / double(fluid_steps) : 0.0,
              fluid_steps ? double(pressure_its_total) / double(fluid_steps) : 0.0);
  } else {
    const auto& ct = coupled_->timers(); // rank 0's own times, like the particle time
    log.infof("done: {} particle steps and {} fluid steps of {} particles in {:.3f} s: {:.4g} "
              "particle-steps/s, {:.2f} SIMPLE iterations per fluid step",
              out.steps, fluid_steps, engine_->global_count(), loop,
              loop > 0 ? steps * double(engine_->global_count()) / loop : 0.0,
              fluid_steps ? double(simple_total) / double(fluid_steps) : 0.0);
    log.infof("cost split (rank 0): particles (DEM + fluid forces) {:.3f} s, voidage and "
              "exchange {:.3f} s, fluid {:.3f} s, other (diagnostics reductions, watchdog) "
              "{:.3f} s",
              particle_seconds, ct.get(Phase::Voidage), ct.get(Phase::Fluid),
              loop - particle_seconds - ct.get(Phase::Voidage) - ct.get(Phase::Fluid));
    log.info("time per particle phase (max/mean over ranks shows load imbalance):\n" +
             engine_->timers().report(comm_, particle_seconds));
  }
  if (engine_ && o.final_state) engine_->write_state_csv(o.directory + "/final_particles.csv");
  std::string files = engine_ ? "diagnostics.csv" : "";
  auto add = [&](bool on, const char* f) {
    if (on) files += (files.empty() ? "" : ", ") + std::string(f);
  };
  add(engine_ && c_.ntypes() >= 2, "profiles.csv");
  add(fluid_ != nullptr, "fluid_diagnostics.csv");
  add(kind_ == Kind::Coupled, "voidage_layers.csv");
  add(!o.probes.empty(), "probes.csv");
  add(o.bubbles.enabled, "bubbles.csv, bubble_stats.csv");
  add(engine_ && o.final_state, "final_particles.csv");
  add(last_checkpoint > first, "checkpoints/");
  log.infof("output written to {}/ ({})", dir, files);
  return out;
}

Outcome run_case(MPI_Comm comm, const config::Case& c, const std::string& restart, bool quiet) {
  config::Case seg = c; // the segments' case: the Drivers keep a reference to it
  std::string from = restart;
  Outcome total;
  for (;;) {
    Outcome o;
    {
      Driver d(comm, seg, quiet);
      d.start(from);
      o = d.run();
    }
    total.steps += o.steps, total.loop_seconds += o.loop_seconds;
    total.stop_signal = o.stop_signal;
    if (o.rebalance[0].empty()) return total;
    ++total.rebalances;
    seg.ranges = o.rebalance;
    from = o.checkpoint;
  }
}

} // namespace px::run
