cmake_minimum_required(VERSION 3.25)
project(px-hpc VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PX_NATIVE "Optimise for the build machine (-march=native); OFF for portable binaries or valgrind" ON)
option(PX_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(PX_BUILD_TESTS "Build the test suite" ON)
option(PX_LONG_TESTS "Also register the long validation tier (label long, minutes per test)" OFF)

set(PX_WARNINGS -Wall -Wextra -Wpedantic -Wshadow)
if(PX_NATIVE)
  add_compile_options(-march=native)
endif()
if(PX_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# ---- dependencies: Debian 12 packages only ---------------------------------------------------
find_package(MPI REQUIRED COMPONENTS C CXX)
find_package(PkgConfig REQUIRED)
pkg_check_modules(PETSC REQUIRED IMPORTED_TARGET PETSc>=3.18)
pkg_check_modules(HDF5 REQUIRED IMPORTED_TARGET hdf5-openmpi)
pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus>=3.3)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(ZLIB REQUIRED)

# pkg-config imported targets put their include dirs as normal (-I) paths; mark them SYSTEM so
# warnings inside third-party headers do not break a warnings-clean build (pitfalls.md).
foreach(tgt PkgConfig::PETSC PkgConfig::HDF5 PkgConfig::TOMLPP)
  get_target_property(_inc ${tgt} INTERFACE_INCLUDE_DIRECTORIES)
  if(_inc)
    set_target_properties(${tgt} PROPERTIES INTERFACE_SYSTEM_INCLUDE_DIRECTORIES "${_inc}")
  endif()
endforeach()

# Source revision at configure time (restart files record it; "unknown" outside a git checkout)
set(PX_GIT_REVISION "unknown")
find_package(Git QUIET)
if(GIT_FOUND)
  execute_process(COMMAND ${GIT_EXECUTABLE} describe --always --dirty
                  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} OUTPUT_VARIABLE _rev
                  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE _rc)
  if(_rc EQUAL 0 AND _rev)
    set(PX_GIT_REVISION "${_rev}")
  endif()
endif()
configure_file(include/px/core/version.hpp.in ${CMAKE_BINARY_DIR}/generated/px/core/version.hpp)

# ---- libraries: one per layer, link dependencies pointing one way (docs/design.md, "Layers") ---
# px_layer(NAME SOURCES ... USES layers and packages ... PRIVATE packages ...). A layer may include
# the headers of the layers it USES (directly or through them) and its own, nothing else:
# tests/layering.py reads these calls and checks every #include of src/ and include/ against them.
function(px_layer name)
  cmake_parse_arguments(A "" "" "SOURCES;USES;PRIVATE" ${ARGN})
  add_library(${name} STATIC ${A_SOURCES})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR}/include
                                            ${CMAKE_BINARY_DIR}/generated)
  target_compile_options(${name} PRIVATE ${PX_WARNINGS})
  target_link_libraries(${name} PUBLIC ${A_USES} PRIVATE ${A_PRIVATE})
endfunction()

px_layer(px_core
  SOURCES src/core/about.cpp src/core/error.cpp src/core/log.cpp src/core/timers.cpp
          src/core/signals.cpp
  USES MPI::MPI_CXX PkgConfig::PETSC Eigen3::Eigen fmt::fmt
  PRIVATE PkgConfig::HDF5)
px_layer(px_config # the case file and the timeline of events
  SOURCES src/config/reader.cpp src/config/case.cpp src/config/hertz.cpp src/config/fluid_case.cpp
          src/config/timeline_case.cpp src/config/coupling.cpp src/config/coupling_case.cpp
          src/config/magnetic_case.cpp
          src/timeline/timeline.cpp
  USES px_core
  PRIVATE PkgConfig::TOMLPP)
px_layer(px_grid SOURCES src/grid/decomposition.cpp src/grid/staggered.cpp USES px_config)
px_layer(px_storage # checkpoint files and CSV series: formats, no physics
  SOURCES src/io/checkpoint.cpp src/io/series.cpp
  USES px_core
  PRIVATE PkgConfig::HDF5 ZLIB::ZLIB)
px_layer(px_particles SOURCES src/dem/particles.cpp USES px_core) # the store and its field table
px_layer(px_parallel SOURCES src/parallel/exchange.cpp USES px_particles px_grid)
px_layer(px_dem
  SOURCES src/dem/contact.cpp src/dem/magnetic.cpp src/dem/models.cpp src/dem/neighbor.cpp src/dem/placement.cpp src/dem/engine.cpp
          src/dem/engine_checkpoint.cpp src/dem/engine_output.cpp
          src/dem/field_io.cpp
  USES px_parallel px_storage px_config)
# the dipole pair loop and the contact lanes (dem/contact_lanes.hpp) vectorize only if sqrt need
# not set errno and the selects may evaluate both sides (no floating-point traps are enabled;
# the results are the same IEEE operations)
set(PX_LANE_OPTIONS "-fno-math-errno;-fno-trapping-math")
set_source_files_properties(src/dem/magnetic.cpp src/dem/models.cpp PROPERTIES COMPILE_OPTIONS
                            "${PX_LANE_OPTIONS}")
px_layer(px_fluid
  SOURCES src/fluid/access.cpp src/fluid/coo.cpp src/fluid/inlet.cpp src/fluid/solver.cpp src/fluid/checkpoint.cpp
  USES px_grid px_storage)
px_layer(px_coupling
  SOURCES src/coupling/drag.cpp src/coupling/voidage.cpp src/coupling/sampler.cpp
          src/coupling/filter.cpp src/coupling/self_slip.cpp src/coupling/chain_drag.cpp
          src/coupling/coupled.cpp src/coupling/watchdog.cpp
  USES px_dem px_fluid)
px_layer(px_output # frames, diagnostics and probes, checkpoint policy and restart checks
  SOURCES src/io/frames.cpp src/io/restart.cpp src/io/diagnostics.cpp src/io/bubbles.cpp
  USES px_dem px_fluid px_storage
  PRIVATE PkgConfig::HDF5)
px_layer(px_run SOURCES src/run/driver.cpp src/run/balance.cpp USES px_coupling px_output) # the one run driver
add_library(px INTERFACE) # everything: the executables and the tests
target_link_libraries(px INTERFACE px_run)

add_executable(px-hpc solvers/px-hpc/main.cpp)
target_compile_options(px-hpc PRIVATE ${PX_WARNINGS})
target_link_libraries(px-hpc PRIVATE px CLI11::CLI11)
add_executable(px-drag solvers/px-drag/main.cpp) # a drag law's force by hand (docs/case-reference)
target_compile_options(px-drag PRIVATE ${PX_WARNINGS})
target_link_libraries(px-drag PRIVATE px CLI11::CLI11)
set_target_properties(px-hpc PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

add_executable(px-bench-pressure solvers/px-bench-pressure/main.cpp)
target_compile_options(px-bench-pressure PRIVATE ${PX_WARNINGS})
target_link_libraries(px-bench-pressure PRIVATE px CLI11::CLI11)
set_target_properties(px-bench-pressure PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

add_executable(px-bench-io solvers/px-bench-io/main.cpp)
target_compile_options(px-bench-io PRIVATE ${PX_WARNINGS})
target_link_libraries(px-bench-io PRIVATE px CLI11::CLI11)
set_target_properties(px-bench-io PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

if(PX_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
