#pragma once
/// \file The validated case: typed, immutable parameter structs read from a TOML case file
/// (docs/case-reference.md documents every key). Everything here is checked before any time
/// stepping; a bad value throws px::InputError naming file, line, key, value and what is allowed.
#include "px/config/coupling.hpp"
#include "px/config/fluid.hpp"
#include "px/config/magnetic.hpp"
#include "px/config/timeline.hpp"
#include "px/core/vec.hpp"

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace px::config {

enum class Integrator { VelocityVerlet, EulerThesis, EulerSymplectic, AdamsBashforth2 };
const char* name(Integrator i);

enum class SizeKind { Monodisperse, Uniform, Normal, Lognormal, Discrete };
const char* name(SizeKind k);

/// Diameter distribution of one particle type [m]. Normal and lognormal are given by the mean
/// and standard deviation of the diameter itself and are truncated to [d_min, d_max].
struct SizeDistribution {
  SizeKind kind = SizeKind::Monodisperse;
  double d = 0;                             ///< monodisperse diameter [m]
  double d_min = 0, d_max = 0;              ///< bounds (uniform, normal, lognormal) [m]
  double d_mean = 0, d_std = 0;             ///< normal, lognormal [m]
  std::vector<double> diameters, fractions; ///< discrete: sizes [m] and number fractions [-]
  double smallest() const;
  double largest() const;
  double mean_volume() const; ///< expected particle volume [m^3] (for bulk-volume fills)
};

/// A per-particle property drawn about its type's value: constant (the value itself), uniform
/// on [lo, hi], or normal with the type's value as mean and standard deviation `std`,
/// truncated to [lo, hi]. Drawn from (run.seed, particle id), so it does not depend on the rank
/// count.
enum class PropertyKind { Constant, Uniform, Normal };
struct PropertyDistribution {
  PropertyKind kind = PropertyKind::Constant;
  double lo = 0, hi = 0, std = 0;
};

struct ParticleType {
  std::string name;
  double density = 0; ///< [kg/m^3] (with a distribution: its mean, or the uniform's midpoint)
  PropertyDistribution density_distribution;
  /// the smallest and largest density a particle of the type can draw [kg/m^3]
  double density_min() const {
    return density_distribution.kind == PropertyKind::Constant ? density : density_distribution.lo;
  }
  double density_max() const {
    return density_distribution.kind == PropertyKind::Constant ? density : density_distribution.hi;
  }
  SizeDistribution size;
  /// Volume susceptibility chi_p of the particle material [-] (physics.md §5.2); 0: not
  /// magnetic. The force models use the sphere's effective chi_p / (1 + chi_p / 3).
  double susceptibility = 0;
  PropertyDistribution susceptibility_distribution; ///< drawn per particle like the density
  double effective_susceptibility() const { return susceptibility / (1 + susceptibility / 3); }
  /// Material of the type (contact.model = "hertz-mindlin" only; 0 otherwise)
  double youngs_modulus = 0; ///< [Pa]
  double poisson_ratio = 0;  ///< [-]
};

/// The normal/tangential force law of all contacts (contact.model).
enum class ContactKind { Linear, HertzMindlin };
const char* name(ContactKind k);

/// One pair of types or a type against the walls (physics.md §4). The linear law is a spring-
/// dashpot with a Coulomb slider; Hertz-Mindlin takes its stiffnesses from the two materials
/// (e_star, g_star) and damps with Tsuji's delta^{1/4} dashpot (alpha from the restitution).
struct ContactLaw {
  double kn = 0;          ///< linear: normal stiffness [N/m]
  double kt = 0;          ///< linear: tangential stiffness [N/m]
  double restitution = 1; ///< normal coefficient of restitution e in (0, 1]
  double friction = 0;    ///< Coulomb coefficient mu >= 0
  double zeta_n = 0;      ///< linear: normal damping ratio, from e: -ln e / sqrt(pi^2 + ln^2 e)
  double zeta_t = 0;      ///< linear: tangential damping ratio (default zeta_n, thesis Eq. 2.3.4)
  /// Rolling resistance mu_r >= 0 (both laws): a torque mu_r R* |F_n| against the relative
  /// rolling rotation (constant directional torque, Ai et al. 2011 model A); 0 = none.
  double rolling_friction = 0;
  /// Hertz-Mindlin: 1/E* = (1 - nu_a^2)/E_a + (1 - nu_b^2)/E_b [Pa],
  /// 1/G* = 2 (2 - nu_a)(1 + nu_a)/E_a + 2 (2 - nu_b)(1 + nu_b)/E_b [Pa]
  double e_star = 0, g_star = 0;
  double alpha = 0; ///< Hertz-Mindlin: Tsuji damping, eta_n = alpha sqrt(m* K) delta^{1/4}
  /// Hertz-Mindlin wall laws: the wall's material (0: a wall of the particle's own material)
  double wall_youngs_modulus = 0, wall_poisson_ratio = 0;
};

struct ContactSection {
  ContactKind kind = ContactKind::Linear;
  /// Hertz-Mindlin: the normal impact speed its contact time (and so the dt rule) and the
  /// overlap figures of --check are evaluated at [m/s] (t_c ~ v^{-1/5})
  double impact_speed = 1.0;
  bool rolling = false;         ///< some law has rolling_friction > 0 (derived)
  bool clip_attractive = false; ///< clip the normal force at zero (no pull)
  /// Velocity the normal dashpots see under velocity Verlet: true ("predicted") the end-of-step
  /// velocity with the contact's own force implicit and the onset / separation inside a step
  /// resolved (second order, docs/verification.md); false ("half-step") the half-step velocity
  /// as LAMMPS/LIGGGHTS (first order in the restitution). Other integrators: half-step always.
  bool predicted_dashpot = true;
  std::vector<ContactLaw> pair; ///< ntypes x ntypes, symmetric
  std::vector<ContactLaw> wall; ///< per type
  const ContactLaw& of(int a, int b, int ntypes) const { return pair[a * ntypes + b]; }
};

enum class PlacementMethod { Lattice, File };
enum class FileFormat { LammpsData, Csv };

struct Placement {
  PlacementMethod method = PlacementMethod::Lattice;
  int type = 0; ///< index into Case::types
  // lattice
  Vec3 lo{0, 0, 0}, hi{0, 0, 0}; ///< fill region [m]
  std::int64_t count = 0;        ///< resolved particle count (given, or from a bulk volume)
  double bulk_volume = 0;        ///< [m^3], 0 if the count was given
  double packing_fraction = 0.6; ///< solid fraction of the bulk volume [-]
  double spacing = 1.1;          ///< lattice spacing / largest diameter [-]
  double jitter = 0;             ///< random displacement / half the gap [-]
  std::int64_t capacity = 0;     ///< lattice sites in the region (derived)
  Vec3 velocity{0, 0, 0};        ///< [m/s]
  double velocity_jitter = 0;    ///< uniform in [-v, v] per component [m/s]
  // file
  std::string path; ///< resolved against the case file's folder
  FileFormat format = FileFormat::LammpsData;
  std::array<int, 2> tile{1, 1}; ///< lateral copies in x and y
  Vec3 offset{0, 0, 0};          ///< shift of the file's coordinates [m]
  Vec3 tile_period{0, 0, 0};     ///< tile spacing [m]; default: the file's box (LAMMPS data)
};

struct Domain {
  Vec3 size{0, 0, 0};                                ///< column [0,Lx] x [0,Ly] x [0,Lz] [m]
  std::array<bool, 3> periodic{false, false, false}; ///< x, y, z (z: a fully periodic box)
  bool top_wall = true;
  /// With an open top (top_wall = false): a particle whose centre passes z = Lz is removed and
  /// counted (true, `top_exit = "remove"`) or stops the run with a message (false, "stop").
  bool remove_at_top = false;
  std::array<int, 3> cells{0, 0, 0}; ///< fluid grid (defines the decomposition)
};

struct Run {
  double dt = 0;              ///< particle time step [s]
  std::int64_t steps = 0;     ///< number of steps
  bool from_end_time = false; ///< steps came from run.end_time (a coupled case rounds them up)
  Integrator integrator = Integrator::VelocityVerlet;
  bool allow_unsafe_dt = false;
  std::uint64_t seed = 12345;
  Vec3 gravity{0, 0, -9.81}; ///< [m/s^2]
};

/// A virtual pressure probe ([[output.probe]], fluid runs): a column of probes.csv.
struct Probe {
  std::string name;       ///< column name: letters, digits, '_', '-', '.'
  Vec3 position{0, 0, 0}; ///< inside the domain [m]
};

/// [output.bubbles]: bubble statistics from the fluid voidage during the run (physics.md §11.5;
/// docs/output.md, "Bubbles").
struct Bubbles {
  bool enabled = false;
  std::int64_t every = 0;     ///< steps between samples
  double threshold = 0.8;     ///< a cell with eps > threshold is bubble [-]
  int min_cells = 2;          ///< components of fewer cells are dropped (noise)
  double z_min = 0;           ///< cells whose centres lie below z_min are never bubble [m]
  bool depth_average = false; ///< the 2-D view: the mean over y instead of one y layer
  int slice_layer = 0;        ///< the 2-D view's y cell layer (0: against the wall y = 0)
};

struct Output {
  std::string directory;              ///< output folder
  std::int64_t progress_every = 0;    ///< steps between progress lines (0: about 20 per run)
  std::int64_t diagnostics_every = 0; ///< steps between diagnostics rows (0: about 100 per run)
  bool final_state = true; ///< write the final particle state (one CSV, all ranks collectively)
  std::int64_t frames_every = 0; ///< steps between HDF5 frames (0: none); frame 0 at the start
  bool float32 = true;           ///< precision of the frames' floating-point fields
  /// Optional per-particle fields of the frames: "force", "torque" (N x 3), "mass" (N).
  std::vector<std::string> particle_fields;
  std::int64_t checkpoint_every = 0; ///< steps between checkpoints (0: none by step count)
  double checkpoint_minutes = 0;     ///< wall-clock minutes between checkpoints (0: none)
  int checkpoint_keep = 3;           ///< newest checkpoints kept
  bool checkpoint_at_end = true;     ///< write one after the last step
  std::vector<Probe> probes;         ///< pressure probes (fluid runs only)
  std::int64_t probe_every = 1;      ///< steps between probes.csv rows (>= 1)
  Bubbles bubbles;                   ///< [output.bubbles] (fluid runs only)
};

/// [parallel] load balance (docs/case-reference.md, "[parallel]"; src/run/balance.cpp): every
/// `every` steps the modelled cost of each rank, cells + weight x particles, is compared; above
/// `threshold` (max / mean) the ownership ranges are recomputed along the split axes and the run
/// continues on them from a checkpoint.
struct Balance {
  bool enabled = false;
  std::int64_t every = 0;  ///< steps between checks
  double threshold = 1.15; ///< max / mean of the modelled cost that triggers a rebalance
  double weight = 0;       ///< cells a particle costs (0: measured from the run's timers)
};

struct Watchdog {
  double max_overlap = 0.1; ///< largest overlap / smaller diameter before stopping [-]
};

struct Case {
  std::string file; ///< case file path as given
  std::string name; ///< file stem
  Run run;
  Domain domain;
  std::array<int, 3> ranks{0, 0, 1}; ///< rank grid, 0 = let PETSc decide
  Balance balance;                   ///< [parallel] balance keys
  /// Cells per rank along x, y, z (the load balancer's ownership ranges; empty: even blocks).
  /// Not a case key: set by run::run_case between the segments of a balanced run.
  std::array<std::vector<std::int64_t>, 3> ranges;
  double skin = 0; ///< neighbour-list skin [m]
  /// neighbor.sort: owned particles in a Morton order of their search bins (the canonical pair
  /// order follows it) instead of id order
  bool spatial_sort = true;
  std::vector<ParticleType> types;
  ContactSection contact;
  std::vector<Placement> placement;
  Output output;
  Watchdog watchdog;
  Fluid fluid; ///< [fluid]; fluid.enabled is false when the section is absent
  /// [coupling]; coupling.enabled when the case has both [fluid] and [[particles]]
  Coupling coupling;
  /// [magnetic]; magnetic.enabled when the section is present
  Magnetic magnetic;
  /// [[timeline]] events in file order (inactive ones included)
  std::vector<Event> timeline;

  int ntypes() const { return int(types.size()); }
  double largest_diameter() const;
  double smallest_diameter() const;
};

/// Derived values printed by --check and used by the time-step rule (physics.md §9.2).
struct Derived {
  double t_contact = 0; ///< pi sqrt(m*_min / kn) over pairs and walls [s] (inf: no particles)
  std::string t_contact_setter; ///< which pair or wall sets it
  /// Steps per contact below which dt is refused, by integrator: 10 for velocity Verlet and
  /// symplectic Euler; 40 for Adams-Bashforth 2 (its rebound is 7.7 % too fast at 10); 300 for
  /// the thesis' forward Euler, which multiplies the rebound speed by about exp(pi^2 / (2 N))
  /// at N steps per contact (1.7 % at 300; 28 % at 20, where a restitution of 0.9 comes out as
  /// 1.15). tests/verification/test_dem_physics.cpp checks every integrator at its limit.
  int min_steps_per_contact = 10;
  double dt_max = 0;  ///< refuse dt above t_c / min_steps_per_contact [s]
  double dt_warn = 0; ///< warn above dt_max / 2 [s]
};
Derived derive(const Case& c);

/// Load and validate a case. `overrides` are "dotted.key=TOML value" strings (--set), applied
/// before validation. Throws InputError.
Case load_case(const std::string& path, const std::vector<std::string>& overrides = {});
/// Same, from TOML text (tests); `file` names it in messages, `dir` resolves relative paths.
Case load_case_text(const std::string& text, const std::string& file,
                    const std::vector<std::string>& overrides = {}, const std::string& dir = ".");

/// Human-readable resolved configuration with defaults and derived values (for --check).
std::string describe(const Case& c);

} // namespace px::config
