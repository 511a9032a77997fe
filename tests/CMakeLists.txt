find_package(GTest REQUIRED)

# Environment for MPI tests run as root in containers and CI (harmless otherwise).
set(PX_TEST_ENV "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_rmaps_base_oversubscribe=1")

# ---- serial unit tests ---------------------------------------------------------------------
add_executable(px_unit_tests unit/test_config.cpp unit/test_kernels.cpp unit/test_contact_lanes.cpp
               unit/test_placement.cpp
               unit/test_timeline.cpp unit/test_drag.cpp unit/test_series.cpp
               unit/mpi_main.cpp)
target_link_libraries(px_unit_tests PRIVATE px GTest::gtest)
# the lanes compiled as in src/dem/models.cpp
set_source_files_properties(unit/test_contact_lanes.cpp PROPERTIES COMPILE_OPTIONS
                            "${PX_LANE_OPTIONS}")
target_compile_options(px_unit_tests PRIVATE ${PX_WARNINGS})
target_compile_definitions(px_unit_tests PRIVATE PX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_test(NAME unit COMMAND px_unit_tests)
set_tests_properties(unit PROPERTIES LABELS unit TIMEOUT 120 ENVIRONMENT "${PX_TEST_ENV}")

# ---- MPI tests: any rank count; registered at 1, 2 and 3 ranks -------------------------------
# SHARDS n splits the binary's tests into n CTest tests (gtest sharding: every rank of a run
# gets the same shard), so no single CTest test runs past the 90 s budget of the suite.
function(px_mpi_test name)
  cmake_parse_arguments(A "" "TIMEOUT;LABEL;SHARDS" "SOURCES;RANKS" ${ARGN})
  if(NOT A_SHARDS)
    set(A_SHARDS 1)
  endif()
  add_executable(${name} ${A_SOURCES} unit/mpi_main.cpp)
  target_link_libraries(${name} PRIVATE px GTest::gtest)
  target_compile_options(${name} PRIVATE ${PX_WARNINGS})
  target_compile_definitions(${name} PRIVATE PX_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                           PX_BINARY_DIR="${CMAKE_BINARY_DIR}")
  foreach(np ${A_RANKS})
    set(extra "")
    if(np GREATER 2)
      set(extra "--oversubscribe")
    endif()
    math(EXPR last "${A_SHARDS} - 1")
    foreach(shard RANGE ${last})
      set(tname ${name}_np${np})
      set(env "${PX_TEST_ENV}")
      if(A_SHARDS GREATER 1)
        set(tname ${name}_np${np}_${shard})
        list(APPEND env "GTEST_TOTAL_SHARDS=${A_SHARDS}" "GTEST_SHARD_INDEX=${shard}")
      endif()
      add_test(NAME ${tname}
               COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_NUMPROC_FLAG} ${np} ${extra}
                       ${MPIEXEC_PREFLAGS} $<TARGET_FILE:${name}> ${MPIEXEC_POSTFLAGS})
      set_tests_properties(${tname} PROPERTIES PROCESSORS ${np} TIMEOUT ${A_TIMEOUT}
                           LABELS "${A_LABEL};np${np}" ENVIRONMENT "${env}")
    endforeach()
  endforeach()
endfunction()

px_mpi_test(px_parallel_tests SOURCES mpi/test_parallel.cpp RANKS 1 2 3 TIMEOUT 600 LABEL mpi)
# the particle field table: every field through every communication and restart path
px_mpi_test(px_field_tests SOURCES mpi/test_fields.cpp RANKS 1 2 3 TIMEOUT 120 LABEL mpi)
# the force-model list: a model with a reach beyond contact (lists, ghosts, rank invariance)
px_mpi_test(px_force_model_tests SOURCES mpi/test_force_models.cpp RANKS 1 2 3 TIMEOUT 120
            LABEL mpi)
# magnetic force models against closed forms (issue 18)
px_mpi_test(px_magnetic_tests SOURCES mpi/test_magnetic.cpp RANKS 1 2 TIMEOUT 120 LABEL mpi)
# load balance: the layer split, a rebalanced run against an unbalanced one (issue 19)
px_mpi_test(px_balance_tests SOURCES mpi/test_balance.cpp RANKS 1 2 TIMEOUT 120 LABEL mpi)
# bubbles in the voidage: labelling, tracking, the run's bubbles.csv (issue 19)
px_mpi_test(px_bubble_tests SOURCES mpi/test_bubbles.cpp RANKS 1 2 TIMEOUT 120 LABEL mpi)
px_mpi_test(px_diagnostics_tests SOURCES mpi/test_diagnostics.cpp RANKS 1 2 3 TIMEOUT 300
            LABEL mpi)
px_mpi_test(px_verification_tests SOURCES verification/test_dem_physics.cpp RANKS 1 2
            TIMEOUT 600 LABEL verification)
# Hertz-Mindlin and the rolling resistance against closed forms
px_mpi_test(px_contact_law_tests SOURCES verification/test_contact_laws.cpp RANKS 1 2
            TIMEOUT 300 LABEL verification)

# ---- command line: error paths of the executable ---------------------------------------------
set(bad ${PROJECT_SOURCE_DIR}/cases/tests)
function(px_cli_test name regex)
  add_test(NAME cli_${name} COMMAND $<TARGET_FILE:px-hpc> ${ARGN})
  set_tests_properties(cli_${name} PROPERTIES LABELS cli TIMEOUT 60 ENVIRONMENT "${PX_TEST_ENV}"
                       PASS_REGULAR_EXPRESSION "${regex}"
                       FAIL_REGULAR_EXPRESSION "MPI_ABORT|Segmentation|internal error")
endfunction()
px_cli_test(help "--check" --help)
# px-drag: a law's force by hand; at zero slip Schiller-Naumann is Stokes' drag (F / Stokes = 1)
add_test(NAME cli_drag COMMAND $<TARGET_FILE:px-drag> --law schiller-naumann --slip 0
         --diameter 1e-3 --fluid-density 1000 --viscosity 1e-3 --particle-density 2500)
set_tests_properties(cli_drag PROPERTIES LABELS cli TIMEOUT 30
                     PASS_REGULAR_EXPRESSION "schiller-naumann +[0-9.e-]+ +0 +1 +[0-9.e-]+")
add_test(NAME cli_drag_bad_voidage COMMAND $<TARGET_FILE:px-drag> --voidage 1.5 --slip 0.1
         --diameter 1e-3 --fluid-density 1000 --viscosity 1e-3)
set_tests_properties(cli_drag_bad_voidage PROPERTIES LABELS cli TIMEOUT 30
                     PASS_REGULAR_EXPRESSION "--voidage.*1.5")
px_cli_test(version "PETSc 3\\.18" --version)
px_cli_test(check "largest safe dt.*OK" ${PROJECT_SOURCE_DIR}/cases/examples/column.toml --check)
# per law: contact time and the impact speed that reaches watchdog.max_overlap (issue 16, item 9)
px_cli_test(check_contact_limits
            "contact    glass-glass: kn.*t_c [0-9.e-]+ s, overlap .* at 1 m/s, watchdog.max_overlap reached at [0-9.]+ m/s.*wall       glass: .*watchdog.max_overlap reached at"
            ${PROJECT_SOURCE_DIR}/cases/examples/column.toml --check)
px_cli_test(check_dashpot "dashpot_velocity = .predicted. .half-step: only velocity Verlet predicts"
            ${PROJECT_SOURCE_DIR}/cases/examples/column.toml --check
            --set run.integrator=\"adams-bashforth-2\" --set run.allow_unsafe_dt=true)
px_cli_test(bad_dashpot "contact.dashpot_velocity.*predicted.*half-step"
            ${PROJECT_SOURCE_DIR}/cases/examples/column.toml --check --set contact.dashpot_velocity=\"full\")
# frame fields come from the particle field table: a coupled run's drag rate is not a field of a
# particle-only case (refused by --check, naming the key and the allowed fields); a coupled case
# takes it
px_cli_test(output_field_of_other_model
            "output.particle_fields has 'drag_rate', which is not an optional particle field of this case; allowed: mass, force, torque"
            ${PROJECT_SOURCE_DIR}/cases/examples/column.toml --check
            --set "output.particle_fields=[\"drag_rate\"]")
px_cli_test(output_field_coupled "OK"
            ${PROJECT_SOURCE_DIR}/cases/verification/homogeneous-bed.toml --check
            --set "output.particle_fields=[\"drag_rate\", \"force\"]")
px_cli_test(timeline_check "timeline   \\[0\\] gravity_x: from 0 .*m/s\\^2 over the event.*OK"
            ${PROJECT_SOURCE_DIR}/cases/examples/timeline-gravity.toml --check)
px_cli_test(misspelt_key "densty.*did you mean 'density'" ${bad}/bad-misspelt-key.toml --check)
px_cli_test(bad_set "run.dt.*out of range" ${PROJECT_SOURCE_DIR}/cases/examples/column.toml
            --check --set run.dt=-1)
px_cli_test(set_needs_quotes "not valid TOML.*quotes" ${PROJECT_SOURCE_DIR}/cases/examples/column.toml
            --check --set run.integrator=euler)
px_cli_test(missing_file "cannot open the case file" ${bad}/does-not-exist.toml)
px_cli_test(unknown_option "unknown option '--chek'" ${PROJECT_SOURCE_DIR}/cases/examples/column.toml --chek)
px_cli_test(unsafe_dt "exceeds t_c/10.*allow_unsafe_dt" ${bad}/bad-unsafe-dt.toml)
px_cli_test(blow_up "run stopped:.*overlap.*contact time" ${bad}/blow-up-overlap.toml)
# the safe setting the coupling watchdog names for the stiff suspension (fluid step tau_p / 4.5)
# runs it stably: every watchdog quiet to the end
px_cli_test(stiff_suspension_safe "done: 1000 particle steps and 1000 fluid steps"
            ${bad}/stiff-suspension.toml --set coupling.dtratio=1 --output
            ${CMAKE_BINARY_DIR}/cli-stiff)
set_tests_properties(cli_stiff_suspension_safe PROPERTIES
                     FAIL_REGULAR_EXPRESSION "run stopped|MPI_ABORT|Segmentation|internal error")
# PETSc options pass through to PETSc: -options_left reports them as seen by the options database
px_cli_test(petsc_options "Option left: name:-my_petsc_flag value: 3"
            ${PROJECT_SOURCE_DIR}/cases/examples/column.toml --set run.end_time=4e-5 --output
            ${CMAKE_BINARY_DIR}/cli-out -my_petsc_flag 3 -options_left)
set_tests_properties(cli_petsc_options PROPERTIES FAIL_REGULAR_EXPRESSION "input error|MPI_ABORT|Segmentation")
px_mpi_test(px_fluid_tests SOURCES verification/test_fluid.cpp RANKS 1 2 TIMEOUT 600 SHARDS 3
            LABEL verification)

# ---- fluid: command line, PETSc options and case-file errors ----------------------------------
set(ver ${PROJECT_SOURCE_DIR}/cases/verification)
# -ksp_type on the command line replaces the case file's CG for the pressure correction
px_cli_test(fluid_petsc_options "KSP Object: 1 MPI process.*type: gmres"
            ${ver}/poiseuille-plane.toml --set run.steps=1 --output ${CMAKE_BINARY_DIR}/cli-out
            -ksp_type gmres -ksp_view)
px_cli_test(fluid_run "done: 40 fluid steps" ${ver}/ergun-fixed-bed.toml --output
            ${CMAKE_BINARY_DIR}/cli-out)
px_cli_test(fluid_misspelt_key "viscosty.*did you mean 'viscosity'" ${ver}/ergun-fixed-bed.toml
            --check --set fluid.viscosty=1.0)
px_cli_test(fluid_inlet_needs_outlet "bottom.*needs top = .outlet." ${ver}/ergun-fixed-bed.toml
            --check --set fluid.boundary.top=\"no-slip\")
px_cli_test(fluid_periodic_wall "fluid.boundary.x is given but domain.periodic.0. = true"
            ${ver}/ergun-fixed-bed.toml --check --set fluid.boundary.x=\"no-slip\")
px_cli_test(fluid_bad_relax "relax_velocity.*out of range|relax_velocity.*must"
            ${ver}/ergun-fixed-bed.toml --check --set fluid.simple.relax_velocity=1.5)
px_cli_test(fluid_diverges "run stopped: fluid step 1.*SIMPLE did not converge.*hint"
            ${ver}/ergun-fixed-bed.toml --set fluid.simple.max_iterations=2)
px_cli_test(fluid_bad_profile "inlet-profile.csv. has 2 rows; domain.cells.1. = 3"
            ${bad}/inlet-profile.toml --check --set domain.cells=[4,3,8])

# ---- HDF5 frames read back by an independent reader (h5py), 2 ranks ----------------------------
# Debian's interpreter (its python3-h5py), not one a user's PATH may put first.
find_program(PX_SYSTEM_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT PX_SYSTEM_PYTHON)
  find_program(PX_SYSTEM_PYTHON python3 REQUIRED)
endif()
# A Python check of the executable at 2 ranks: SCRIPT MPIEXEC PX_HPC SOURCE_DIR WORK_DIR
function(px_script_test name script)
  add_test(NAME ${name}
           COMMAND ${PX_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/${script}
                   ${MPIEXEC_EXECUTABLE} $<TARGET_FILE:px-hpc> ${PROJECT_SOURCE_DIR}
                   ${CMAKE_BINARY_DIR}/${name})
  set_tests_properties(${name} PROPERTIES PROCESSORS 2 TIMEOUT 300 LABELS "io;np2"
                       ENVIRONMENT "${PX_TEST_ENV}" FAIL_REGULAR_EXPRESSION "FAIL |Traceback")
endfunction()
add_test(NAME io_frames_h5py
         COMMAND ${PX_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/io/check_frames.py
                 ${MPIEXEC_EXECUTABLE} $<TARGET_FILE:px-hpc> ${PROJECT_SOURCE_DIR}
                 ${CMAKE_BINARY_DIR}/io-frames)
set_tests_properties(io_frames_h5py PROPERTIES PROCESSORS 2 TIMEOUT 300 LABELS "io;np2"
                     ENVIRONMENT "${PX_TEST_ENV}" FAIL_REGULAR_EXPRESSION "FAIL |Traceback")

# ---- checkpoint/restart: bit-for-bit continuation, other rank counts, damaged files ----------
px_mpi_test(px_restart_tests SOURCES mpi/test_restart.cpp RANKS 1 2 TIMEOUT 600 SHARDS 2 LABEL io)
# SIGUSR1 / SIGTERM sent to mpiexec mid-run: a usable checkpoint, identical continuation
add_test(NAME io_signal_restart
         COMMAND ${PX_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/io/check_signal.py
                 ${MPIEXEC_EXECUTABLE} $<TARGET_FILE:px-hpc> ${PROJECT_SOURCE_DIR}
                 ${CMAKE_BINARY_DIR}/io-signal)
set_tests_properties(io_signal_restart PROPERTIES PROCESSORS 2 TIMEOUT 300 LABELS "io;np2"
                     ENVIRONMENT "${PX_TEST_ENV}" FAIL_REGULAR_EXPRESSION "FAIL |Traceback")
# SIGUSR1 during set-up: not a kill; honoured at the first step (checkpoint, exit 5)
px_script_test(io_early_signal io/check_early_signal.py)
# a full disk during a checkpoint at 1 and 2 ranks: exit 6, one message, the last good one stays
px_script_test(io_full_disk io/check_full_disk.py)
# restart files whose per-rank counts disagree: refused at 2 ranks with one message, no hang
px_script_test(io_restart_counts io/check_restart_counts.py)
# output folders that cannot be used: named before any stepping, in --check and in a run
px_cli_test(output_unwritable "output.directory = ./proc.: cannot write into it"
            ${PROJECT_SOURCE_DIR}/cases/examples/column.toml --output /proc)
px_cli_test(output_unwritable_check "output.directory = ./proc/px/out.: /proc cannot be written"
            ${PROJECT_SOURCE_DIR}/cases/examples/column.toml --check --output /proc/px/out)
px_cli_test(output_under_a_file "output.directory = ./dev/null/out.: cannot be created: /dev/null"
            ${PROJECT_SOURCE_DIR}/cases/examples/column.toml --check --output /dev/null/out)
px_cli_test(output_empty "output.directory is empty"
            ${PROJECT_SOURCE_DIR}/cases/examples/column.toml --set output.directory="")
# a misspelt PETSc type is named by --check (case key, or the command-line option)
px_cli_test(petsc_bad_ksp_type "fluid.pressure_solver.ksp_type = .cgg. is not a PETSc KSP type"
            ${ver}/ergun-fixed-bed.toml --check --set fluid.pressure_solver.ksp_type="cgg")
px_cli_test(petsc_bad_pc_type "fluid.momentum_solver.pc_type = .ilux. is not a PETSc PC type"
            ${ver}/ergun-fixed-bed.toml --check --set fluid.momentum_solver.pc_type="ilux")
px_cli_test(petsc_bad_option "command-line options -ksp_type / -pc_type for fluid.pressure_solver"
            ${ver}/ergun-fixed-bed.toml --check -pc_type gammg)
# a lattice count no rank could hold is refused before any allocation (--check places particles)
px_cli_test(count_beyond_memory "placement.0..count = 500000000: the lattice fills ask for"
            ${PROJECT_SOURCE_DIR}/cases/examples/column.toml --check --set domain.size=[1,1,1]
            --set domain.cells=[10,10,10] --set placement.0.region_hi=[1,1,1]
            --set placement.0.count=500000000)
px_cli_test(fluid_density_absurd "fluid.density = 1e-300 is out of range"
            ${ver}/ergun-fixed-bed.toml --check --set fluid.density=1e-300)
# bad restart input on the command line: one message, before any stepping
px_cli_test(restart_missing "restart file .*none.h5: file not found"
            ${PROJECT_SOURCE_DIR}/cases/examples/column.toml --restart ${CMAKE_BINARY_DIR}/none.h5
            --output ${CMAKE_BINARY_DIR}/cli-out)
px_cli_test(restart_latest_none "--restart latest: no checkpoint_.*h5 in"
            ${PROJECT_SOURCE_DIR}/cases/examples/column.toml --restart latest
            --output ${CMAKE_BINARY_DIR}/cli-out-empty)

# ---- coupling: voidage mesh, deposit, interpolation, floor (issue 4) -------------------------
px_mpi_test(px_coupling_tests SOURCES mpi/test_coupling.cpp RANKS 1 2 3 TIMEOUT 300 LABEL mpi)
px_cli_test(coupled_check "\\[coupling\\] drag = di-felice.*voidage cube method.*OK"
            ${PROJECT_SOURCE_DIR}/cases/verification/homogeneous-bed.toml --check)
px_cli_test(coupling_without_fluid "coupling is given but the case does not have both"
            ${PROJECT_SOURCE_DIR}/cases/examples/column.toml --check --set coupling.dtratio=2)
# an outlet policy for a top that is a wall is refused before any stepping
px_cli_test(top_exit_needs_open_top "domain.top_exit.*applies to an open top only"
            ${PROJECT_SOURCE_DIR}/cases/examples/column.toml --check
            --set "domain.top_exit=\"remove\"")
# ---- two-way coupled solver: conservation, stiff and extreme cases (issue 4) ------------------
px_mpi_test(px_coupled_tests SOURCES mpi/test_coupled.cpp RANKS 1 2 TIMEOUT 600 SHARDS 5
            LABEL coupling)
# validation cases 6a-6c of issue 4 and 7a-7b of issue 18 (magnetic closed forms, about 1 s each)
# at 2 ranks: jobs/validate.py runs px-hpc on the case file and
# fails when an error exceeds its tolerance (docs/validation.md); the records land in the build.
# 6b and 6c take 85-100 s each on 2 cores: they are the long tier (label "long", registered with
# -DPX_LONG_TESTS=ON; jobs/long_tests.sh builds and runs that tier).
set(PX_VALIDATIONS 6a 7a 7b)
if(PX_LONG_TESTS)
  list(APPEND PX_VALIDATIONS 6b 6c)
endif()
foreach(v ${PX_VALIDATIONS})
  add_test(NAME validation_${v}
           COMMAND ${PX_SYSTEM_PYTHON} ${PROJECT_SOURCE_DIR}/jobs/validate.py run ${v} --np 2
                   --check --exe $<TARGET_FILE:px-hpc> --mpiexec ${MPIEXEC_EXECUTABLE}
                   --out ${CMAKE_BINARY_DIR}/validation/${v})
  set_tests_properties(validation_${v} PROPERTIES PROCESSORS 2 TIMEOUT 600
                       LABELS "validation;np2" ENVIRONMENT "${PX_TEST_ENV}"
                       FAIL_REGULAR_EXPRESSION "FAIL |Traceback")
  if(NOT v STREQUAL "6a")
    set_tests_properties(validation_${v} PROPERTIES LABELS "validation;long;np2")
  endif()
endforeach()
# the layers of CMakeLists.txt (px_layer) against every #include of src/ and include/
add_test(NAME layering COMMAND ${PX_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/layering.py
                               ${PROJECT_SOURCE_DIR})
set_tests_properties(layering PROPERTIES TIMEOUT 30 LABELS "unit")
# the evaluators behind docs/validation.md (6d reference, 6e surface-velocity fit) on known inputs
add_test(NAME validate_evaluators
         COMMAND ${PX_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_validate.py)
set_tests_properties(validate_evaluators PROPERTIES TIMEOUT 60 LABELS "validation")
# the probe-signal and bubble-size evaluators (jobs/probe_signals.py, jobs/bubble_stats.py)
add_test(NAME signal_evaluators
         COMMAND ${PX_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_signals.py)
set_tests_properties(signal_evaluators PROPERTIES TIMEOUT 60 LABELS "validation")
# the U_mf evaluator of a gas bed's inlet ramp (jobs/gas_umf.py)
add_test(NAME umf_evaluator
         COMMAND ${PX_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_gas_umf.py)
set_tests_properties(umf_evaluator PROPERTIES TIMEOUT 60 LABELS "validation")
# the Ch. 7 gravity-scene evaluator (jobs/gravity_scenes.py)
add_test(NAME gravity_scene_evaluator
         COMMAND ${PX_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_gravity_scenes.py)
set_tests_properties(gravity_scene_evaluator PROPERTIES TIMEOUT 60 LABELS "validation")
# the layer-inversion criterion and scan analysis (jobs/binary_inversion.py)
add_test(NAME binary_inversion_evaluator
         COMMAND ${PX_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_binary_inversion.py)
set_tests_properties(binary_inversion_evaluator PROPERTIES TIMEOUT 60 LABELS "validation")
# joining the output folders of a run continued by a restart (jobs/join_outputs.py)
add_test(NAME join_outputs
         COMMAND ${PX_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_join_outputs.py)
set_tests_properties(join_outputs PROPERTIES TIMEOUT 60 LABELS "validation")
# --check validates a restart file against the case too
px_cli_test(restart_check "restart file .*: file not found"
            ${PROJECT_SOURCE_DIR}/cases/examples/column.toml --check --restart ${CMAKE_BINARY_DIR}/none.h5)

# ---- every shipped case runs a few steps at 1 and at 2 ranks, and the two agree (issue 14) ----
# tests/cases/smoke.toml holds each case's short override; a case without one fails
# cases_all_listed. The list of case files is taken at configure time.
add_test(NAME cases_all_listed
         COMMAND ${PX_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cases/smoke.py --all-listed
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(cases_all_listed PROPERTIES TIMEOUT 30 LABELS "cases"
                     FAIL_REGULAR_EXPRESSION "FAIL |Traceback")
file(GLOB_RECURSE px_case_files RELATIVE ${PROJECT_SOURCE_DIR}/cases CONFIGURE_DEPENDS
     ${PROJECT_SOURCE_DIR}/cases/*.toml)
foreach(rel ${px_case_files})
  string(REGEX REPLACE "[^A-Za-z0-9]+" "_" tag "${rel}")
  string(REGEX REPLACE "_toml$" "" tag "${tag}")
  add_test(NAME case_${tag}
           COMMAND ${PX_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cases/smoke.py
                   ${MPIEXEC_EXECUTABLE} $<TARGET_FILE:px-hpc> ${PROJECT_SOURCE_DIR}
                   ${CMAKE_BINARY_DIR}/cases-smoke ${rel})
  set_tests_properties(case_${tag} PROPERTIES PROCESSORS 2 TIMEOUT 300 LABELS "cases;np2"
                       ENVIRONMENT "${PX_TEST_ENV}" FAIL_REGULAR_EXPRESSION "FAIL |Traceback")
endforeach()
