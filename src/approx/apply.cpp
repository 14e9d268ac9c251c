// Apply for every method: f (at the sources) is gathered into the plan's spatial order, then one
// pass over the target stencils reads the weights once and sums each stencil in a fixed order
// (deterministic for any thread count). Differenced plans (FPM, IFPM) hold weights for
// f_j - f_ref, ref being the target itself or, at a point that is no particle, its nearest
// source. The gathered copy lives in a per-thread buffer that grows once and is then reused, so
// apply allocates nothing after its first call in a thread, and concurrent calls on one const
// approximator never share it.
//
// The order of a stencil's sum, on every build and for every output: the entries in pairs from
// the first, the first entry of each pair into one partial sum and the second into another (each
// from +0, in entry order), then the first partial sum plus the second, and for a value f_ref
// plus that. It is the AVX-512 pass's order (one pair per 512-bit register), and it halves the
// chain of dependent additions of the other passes.
//
// Several fields (apply_many) are taken in chunks of up to max_chunk fields: one pass over the
// weights per chunk, each field summed in the same order as a single apply, so that the
// results equal k separate applies bit for bit.
//
// A plan of order 2 stores 1 + dim + dim(dim+1)/2 weights per entry (value, gradient, Hessian
// upper triangle). Its value and gradient are summed exactly as at order 1 (the Hessian weights
// are skipped, not summed), its Hessian or the Hessian's trace in passes of their own.
//
// The pass is bound by instructions and by the writes of the outputs (each target's rows lie
// anywhere in the caller's numbering) more than by reading the weights (about 18 entries per
// particle in 2D), so it is built twice: for baseline x86-64 (what the library targets) and for
// AVX2 (4 doubles per register), and its part for several fields a third time for AVX-512VL
// (two entries of 4 doubles per 512-bit register), chosen at run time once per process
// (core/simd.hpp; IFPM_SIMD=baseline or avx2 caps the choice). All do the same multiplications
// and additions in the same order in every lane, and none fuses a multiply with an add (AVX2 has
// no FMA; the AVX-512 build, which has, is compiled with contraction off), so their results are
// equal bit for bit.
//
// This file is the dispatch: the gathered copy of f, the chunks of fields, and the choice of
// pass, once per chunk, among apply_baseline.cpp, apply_avx2.cpp and apply_avx512.cpp
// (apply_pass.hpp).
#include <algorithm>
#include <vector>

#include "approx/apply_pass.hpp"
#include "approx/method.hpp"
#include "core/simd.hpp"

namespace ifpm {
namespace {

using apply_pass::BlockPass;
using apply_pass::Output;

// Fields summed together in one pass: 4 covers a 3D velocity plus a scalar, and keeps the
// sums (4 x 4 doubles) in registers.
constexpr std::size_t max_chunk = 4;

// Doubles after the gathered copy of f that the AVX2 pass may read: it loads the FIELDS values
// of a slot as one 4-double register, so the last slot's load reaches up to 3 doubles past it.
constexpr std::size_t gather_padding = 4;

// The calling thread's gathered copy of f, one buffer whatever the chunk size, with
// gather_padding zeros after its `size` values.
double *gather_buffer(std::size_t size) {
  thread_local std::vector<double> gathered;
  if (gathered.size() < size + gather_padding) gathered.resize(size + gather_padding);
  std::fill(gathered.begin() + static_cast<std::ptrdiff_t>(size),
            gathered.begin() + static_cast<std::ptrdiff_t>(size + gather_padding), 0.0);
  return gathered.data();
}

// How many slots ahead of the one it copies the gather asks for the caller's row of f (a read
// prefetch). The rows of consecutive slots lie anywhere in f (the caller's numbering), and the
// out-of-order window alone keeps too few of them in flight once f is out of cache, as it is
// after a pass has streamed a large plan (doc/benchmarks.md, "Figures behind the code's
// comments": the distance chosen and the others tried).
constexpr std::size_t gather_prefetch_distance = 64;

inline void prefetch_read(const double *p) {
#if defined(__GNUC__)
  __builtin_prefetch(p, 0, 0);
#else
  (void)p;
#endif
}

// The pass for this shape on this process's build (simd_level()): AVX-512 for several fields, else
// AVX2, else baseline.
template <std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, std::size_t FIELDS, Output OUT>
BlockPass chosen_pass() {
  const apply_pass::PassShape shape{DIM, ORDER, DIFFERENCED, FIELDS, OUT};
  if (FIELDS > 1 && use_avx512())
    if (const BlockPass pass = apply_pass::avx512_pass(shape)) return pass;
  if (use_avx2())
    if (const BlockPass pass = apply_pass::avx2_pass(shape)) return pass;
  return apply_pass::baseline_pass(shape);
}

template <std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, std::size_t FIELDS, Output OUT>
void apply_chunk(const Approximator &a, std::size_t k, std::size_t first_field, const double *f, double *out,
                 double *out2) {
  const std::vector<StencilBlock> &blocks = a.plan.blocks;
  const std::vector<index_t> &order = a.plan.order;
  double *sorted_f = gather_buffer(order.size() * FIELDS);
  const BlockPass pass = chosen_pass<DIM, ORDER, DIFFERENCED, FIELDS, OUT>();
#pragma omp parallel num_threads(thread_count(a.settings, blocks.size()))
  {
#pragma omp for schedule(static)
    for (std::size_t s = 0; s < order.size(); ++s) {
      if (s + gather_prefetch_distance < order.size()) {  // the row's first and last double
        const double *ahead = &f[order[s + gather_prefetch_distance] * k + first_field];
        prefetch_read(ahead);
        if constexpr (FIELDS > 1) prefetch_read(ahead + FIELDS - 1);
      }
      for (std::size_t c = 0; c < FIELDS; ++c) sorted_f[s * FIELDS + c] = f[order[s] * k + first_field + c];
    }
#pragma omp for schedule(static)
    for (std::size_t b = 0; b < blocks.size(); ++b) {
      pass(blocks[b], a.plan.targets_order(), sorted_f, k, first_field, out, out2);
    }
  }
}

template <std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, Output OUT>
void apply_fields(const Approximator &a, std::size_t k, const double *f, double *out, double *out2) {
  for (std::size_t first = 0; first < k; first += max_chunk) {
    switch (std::min(max_chunk, k - first)) {
      case 1: apply_chunk<DIM, ORDER, DIFFERENCED, 1, OUT>(a, k, first, f, out, out2); break;
      case 2: apply_chunk<DIM, ORDER, DIFFERENCED, 2, OUT>(a, k, first, f, out, out2); break;
      case 3: apply_chunk<DIM, ORDER, DIFFERENCED, 3, OUT>(a, k, first, f, out, out2); break;
      default: apply_chunk<DIM, ORDER, DIFFERENCED, 4, OUT>(a, k, first, f, out, out2); break;
    }
  }
}

template <std::size_t DIM, bool DIFFERENCED, Output OUT>
void apply_order(const Approximator &a, std::size_t k, const double *f, double *out, double *out2) {
  if constexpr (OUT == Output::value_gradient) {
    if (a.plan.taylor_order == 1) return apply_fields<DIM, 1, DIFFERENCED, OUT>(a, k, f, out, out2);
  }
  apply_fields<DIM, 2, DIFFERENCED, OUT>(a, k, f, out, out2);
}

template <bool DIFFERENCED, Output OUT>
void apply_dim(const Approximator &a, std::size_t k, const double *f, double *out, double *out2) {
  switch (a.plan.dim) {
    case 1: apply_order<1, DIFFERENCED, OUT>(a, k, f, out, out2); break;
    case 2: apply_order<2, DIFFERENCED, OUT>(a, k, f, out, out2); break;
    default: apply_order<3, DIFFERENCED, OUT>(a, k, f, out, out2); break;
  }
}

template <Output OUT>
void apply_output(const Approximator &a, std::size_t k, const double *f, double *out, double *out2) {
  if (a.type->differenced)
    apply_dim<true, OUT>(a, k, f, out, out2);
  else
    apply_dim<false, OUT>(a, k, f, out, out2);
}

}  // namespace

void apply_plan(const Approximator &a, std::size_t k, const double *f, double *value, double *grad) {
  apply_output<Output::value_gradient>(a, k, f, value, grad);
}

void apply_plan_hessian(const Approximator &a, std::size_t k, const double *f, double *hess) {
  apply_output<Output::hessian>(a, k, f, hess, nullptr);
}

void apply_plan_hessian_trace(const Approximator &a, std::size_t k, const double *f, double *trace) {
  apply_output<Output::trace>(a, k, f, trace, nullptr);
}

}  // namespace ifpm

// The choice of build is apply's above all (FPM's init follows it): the query lives here.
extern "C" IFPM_API const char *ifpm_simd_path(void) {
  return ifpm::simd_level_name(ifpm::simd_level());
}