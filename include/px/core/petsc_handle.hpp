#pragma once
/// \file Owning handles for PETSc objects: one owner per object, destroyed exactly once when the
/// owner goes (also when a constructor throws halfway), no hand-written destroy sequences.
///   OwnedVec v;  DMCreateGlobalVector(dm, v.out());  VecSet(v, 0);   // converts to Vec
/// Move-only. out() destroys a held object before PETSc writes the new one.
#include <array>
#include <petscdm.h>
#include <petscksp.h>
#include <utility>

namespace px {

template <class T, PetscErrorCode (*Destroy)(T*)> class PetscHandle {
public:
  PetscHandle() = default;
  explicit PetscHandle(T h) : h_(h) {}
  ~PetscHandle() { reset(); }
  PetscHandle(PetscHandle&& o) noexcept : h_(std::exchange(o.h_, nullptr)) {}
  PetscHandle& operator=(PetscHandle&& o) noexcept {
    if (this != &o) reset(), h_ = std::exchange(o.h_, nullptr);
    return *this;
  }
  PetscHandle(const PetscHandle&) = delete;
  PetscHandle& operator=(const PetscHandle&) = delete;

  operator T() const { return h_; } // NOLINT: a handle is used where PETSc takes the object
  T get() const { return h_; }
  /// For PETSc's creators: XCreate(..., h.out()).
  T* out() {
    reset();
    return &h_;
  }
  void reset() {
    if (h_) Destroy(&h_); // PETSc sets h_ to null
    h_ = nullptr;
  }

private:
  T h_ = nullptr;
};

/// The raw objects of an array of handles (for interfaces that take std::array<Vec, 3>).
template <class T, PetscErrorCode (*D)(T*), std::size_t N>
std::array<T, N> raw(const std::array<PetscHandle<T, D>, N>& a) {
  std::array<T, N> r{};
  for (std::size_t k = 0; k < N; ++k) r[k] = a[k].get();
  return r;
}

using OwnedVec = PetscHandle<Vec, VecDestroy>;
using OwnedMat = PetscHandle<Mat, MatDestroy>;
using OwnedKSP = PetscHandle<KSP, KSPDestroy>;
using OwnedDM = PetscHandle<DM, DMDestroy>;
using OwnedNullSpace = PetscHandle<MatNullSpace, MatNullSpaceDestroy>;

} // namespace px
