#pragma once
/// \file Returning scratch memory: a vector's clear() keeps its capacity, so buffers that a
/// rebuild, a checkpoint or a diagnostic needs only while it runs would otherwise stay allocated
/// for the whole run and add to the peak memory of the next phase.

#include <cstddef>
#include <vector>

namespace px {

/// Frees v's storage (size and capacity 0).
template <class T, class A> void release(std::vector<T, A>& v) {
  std::vector<T, A>().swap(v);
}

/// Bytes v holds allocated (its capacity, not its size).
template <class T, class A> std::size_t capacity_bytes(const std::vector<T, A>& v) {
  return v.capacity() * sizeof(T);
}

} // namespace px
