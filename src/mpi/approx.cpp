// libifpm_mpi's C entry points (include/ifpm/ifpm_mpi.h): the distributed approximators on
// libifpm's public API (doc/distributed.md), each call guarded against exceptions and agreed
// over the ranks. The particles' decomposition is decomposition.cpp's, the halos halos.cpp's,
// init init.cpp's and apply apply.cpp's; the messages are exchange.hpp's.
#include <memory>
#include <new>
#include <utility>
#include <vector>

#include <ifpm/ifpm.h>
#include <ifpm/ifpm_mpi.h>

#include "approx_state.hpp"
#include "status.hpp"

using ifpm_mpi::agree;
using ifpm_mpi::ApproxDeleter;
using ifpm_mpi::apply_plan;
using ifpm_mpi::Exchange;
using ifpm_mpi::fail;
using ifpm_mpi::init_plan;
using ifpm_mpi::RankPlan;
using ifpm_mpi::return_to_callers;

namespace {

// Runs body; an exception (out of memory) becomes a status on this rank. One raised inside a
// collective exchange leaves the other ranks waiting in it: doc/distributed.md.
template <class Body>
int guarded(const char *fn, Body &&body) noexcept {
  try {
    return body();
  } catch (const std::bad_alloc &) {
    return fail(IFPM_ENOMEM, "%s: out of memory", fn);
  } catch (...) {
    return fail(IFPM_EINVAL, "%s: internal error", fn);
  }
}

}  // namespace

// The header gives these their default visibility (IFPM_MPI_API).
#define IFPM_MPI_EXPORT extern "C"

IFPM_MPI_EXPORT ifpm_mpi_approx *ifpm_mpi_approx_alloc(MPI_Comm comm, const ifpm_approx_type *T, size_t dim,
                                                       const ifpm_kernel *k) {
  static const char *fn = "ifpm_mpi_approx_alloc";
  if (comm == MPI_COMM_NULL) {
    fail(IFPM_EINVAL, "%s: comm is MPI_COMM_NULL", fn);
    return nullptr;
  }
  ifpm_mpi_approx *result = nullptr;
  std::unique_ptr<ifpm_mpi_approx> a;
  int code = guarded(fn, [&]() -> int {
    a.reset(new ifpm_mpi_approx);
    MPI_Comm_rank(comm, &a->rank);
    MPI_Comm_size(comm, &a->size);
    // The same checks as libifpm's, by allocating one of its approximators.
    std::unique_ptr<ifpm_approx, ApproxDeleter> probe(ifpm_approx_alloc(T, dim, k));
    if (!probe) return fail(ifpm_last_errno(), "%s: rank %d: %s", fn, a->rank, ifpm_last_error());
    a->type = T;
    a->dim = dim;
    double neighbours = 0;
    ifpm_approx_get_param(probe.get(), IFPM_PARAM_SUPPORT_NEIGHBOURS, &neighbours);
    ifpm_approx_get_param(probe.get(), IFPM_PARAM_SUPPORT_FACTOR, &a->automatic.factor);
    a->automatic.neighbours = static_cast<std::size_t>(neighbours);
    if (k) {
      a->kernel.reset(ifpm_kernel_alloc(ifpm_kernel_type_by_name(ifpm_kernel_name(k)), ifpm_kernel_dim(k),
                                        ifpm_kernel_h(k)));
      if (!a->kernel) return fail(ifpm_last_errno(), "%s: rank %d: %s", fn, a->rank, ifpm_last_error());
    }
    return IFPM_SUCCESS;
  });
  if (agree(comm, code) != IFPM_SUCCESS) return nullptr;
  MPI_Comm_dup(comm, &a->comm);
  result = a.release();
  return result;
}

IFPM_MPI_EXPORT void ifpm_mpi_approx_free(ifpm_mpi_approx *a) {
  if (!a) return;
  if (a->comm != MPI_COMM_NULL) MPI_Comm_free(&a->comm);
  delete a;
}

IFPM_MPI_EXPORT int ifpm_mpi_approx_set_param(ifpm_mpi_approx *a, ifpm_param key, double value) {
  static const char *fn = "ifpm_mpi_approx_set_param";
  if (!a) return fail(IFPM_EINVAL, "%s: a is NULL", fn);
  int code = guarded(fn, [&]() -> int {
    // libifpm checks key and value; STRICT is applied here, to the owned particles.
    std::unique_ptr<ifpm_approx, ApproxDeleter> probe(ifpm_approx_alloc(a->type, a->dim, a->kernel.get()));
    if (!probe || ifpm_approx_set_param(probe.get(), key, value) != IFPM_SUCCESS)
      return fail(ifpm_last_errno(), "%s: rank %d: %s", fn, a->rank, ifpm_last_error());
    return IFPM_SUCCESS;
  });
  if ((code = agree(a->comm, code)) != IFPM_SUCCESS) return code;
  if (key == IFPM_PARAM_STRICT)
    a->strict = value != 0;
  else
    a->params.emplace_back(key, value);
  if (key == IFPM_PARAM_SUPPORT_NEIGHBOURS) a->automatic.neighbours = static_cast<std::size_t>(value);
  if (key == IFPM_PARAM_SUPPORT_FACTOR) a->automatic.factor = value;
  return IFPM_SUCCESS;
}

IFPM_MPI_EXPORT int ifpm_mpi_approx_init(ifpm_mpi_approx *a, size_t n_local, const double *x,
                                         const double *volumes) {
  static const char *fn = "ifpm_mpi_approx_init";
  if (!a) return fail(IFPM_EINVAL, "%s: a is NULL", fn);
  return guarded(fn, [&] { return init_plan(*a, n_local, x, volumes); });
}

IFPM_MPI_EXPORT int ifpm_mpi_approx_apply(const ifpm_mpi_approx *a, const double *f, double *value,
                                          double *grad) {
  static const char *fn = "ifpm_mpi_approx_apply";
  if (!a) return fail(IFPM_EINVAL, "%s: a is NULL", fn);
  return guarded(fn, [&] { return apply_plan(*a, fn, 1, false, f, value, grad); });
}

IFPM_MPI_EXPORT int ifpm_mpi_approx_apply_many(const ifpm_mpi_approx *a, size_t k, const double *f,
                                               double *value, double *grad) {
  static const char *fn = "ifpm_mpi_approx_apply_many";
  if (!a) return fail(IFPM_EINVAL, "%s: a is NULL", fn);
  return guarded(fn, [&] { return apply_plan(*a, fn, k, true, f, value, grad); });
}

IFPM_MPI_EXPORT int ifpm_mpi_approx_diagnostics(const ifpm_mpi_approx *a, double *cond, unsigned *flags) {
  static const char *fn = "ifpm_mpi_approx_diagnostics";
  if (!a) return fail(IFPM_EINVAL, "%s: a is NULL", fn);
  return guarded(fn, [&]() -> int {
    int code = a->initialised ? IFPM_SUCCESS : fail(IFPM_ESTATE, "%s: rank %d: not initialised", fn, a->rank);
    if ((code = agree(a->comm, code)) != IFPM_SUCCESS) return code;
    const RankPlan &plan = a->plan;
    std::vector<double> owned_rows(plan.owned.size() * 2), caller_rows;
    for (std::size_t o = 0; o < plan.owned.size(); ++o) {
      owned_rows[2 * o] = plan.owned_cond[o];
      owned_rows[2 * o + 1] = plan.owned_flags[o];  // small bit sets are exact as doubles
    }
    return_to_callers(*a, owned_rows, 2, caller_rows);
    for (std::size_t i = 0; i < plan.n_local; ++i) {
      if (cond) cond[i] = caller_rows[2 * i];
      if (flags) flags[i] = static_cast<unsigned>(caller_rows[2 * i + 1]);
    }
    return IFPM_SUCCESS;
  });
}

IFPM_MPI_EXPORT size_t ifpm_mpi_approx_local_size(const ifpm_mpi_approx *a) {
  return a && a->initialised ? a->plan.n_local : 0;
}

IFPM_MPI_EXPORT size_t ifpm_mpi_approx_owned(const ifpm_mpi_approx *a) {
  return a && a->initialised ? a->plan.owned.size() : 0;
}

IFPM_MPI_EXPORT size_t ifpm_mpi_approx_ghosts(const ifpm_mpi_approx *a) {
  return a && a->initialised ? a->plan.ghosts.size() : 0;
}

IFPM_MPI_EXPORT size_t ifpm_mpi_approx_halo_size(const ifpm_mpi_approx *a) {
  return a && a->initialised ? a->plan.halo_sends.size() : 0;
}

IFPM_MPI_EXPORT size_t ifpm_mpi_approx_apply_bytes(const ifpm_mpi_approx *a, size_t k) {
  if (!(a && a->initialised)) return 0;
  // Items this rank sends to, and receives from, other ranks between the callers and the owners
  // (the Alltoallv's own block stays in the process).
  const Exchange &e = a->plan.to_owners;
  std::size_t to_others = 0, from_others = 0;
  for (int r = 0; r < a->size; ++r)
    if (r != a->rank) to_others += e.send_counts[r], from_others += e.recv_counts[r];
  // f to the owners and to the ghosts (k values each), value and gradient back to the callers.
  const std::size_t values = k * (to_others + a->plan.halo_sends.size() + (a->dim + 1) * from_others);
  return values * sizeof(double);
}

IFPM_MPI_EXPORT ifpm_mpi_approx *ifpm_mpi_approx_alloc_fcomm(MPI_Fint comm, const ifpm_approx_type *T,
                                                             size_t dim, const ifpm_kernel *k) {
  const MPI_Comm c_comm = MPI_Comm_f2c(comm);
  // OpenMPI's MPI_Comm_f2c gives a null pointer, not MPI_COMM_NULL, for a handle it does not
  // know; MPI_Comm() is that null handle whichever type MPI_Comm is.
  if (c_comm == MPI_Comm()) {
    fail(IFPM_EINVAL, "ifpm_mpi_approx_alloc_fcomm: comm %d is not a Fortran communicator handle", (int)comm);
    return nullptr;
  }
  return ifpm_mpi_approx_alloc(c_comm, T, dim, k);
}

IFPM_MPI_EXPORT size_t ifpm_mpi_approx_dim(const ifpm_mpi_approx *a) {
  return a ? a->dim : 0;
}

IFPM_MPI_EXPORT int ifpm_mpi_approx_agree(const ifpm_mpi_approx *a, int code, const char *where,
                                          const char *reason) {
  if (!where) where = "ifpm_mpi_approx_agree";
  if (!a) return fail(IFPM_EINVAL, "%s: a is NULL", where);
  if (code != IFPM_SUCCESS)
    fail(code, "%s: rank %d: %s", where, a->rank, reason ? reason : ifpm_strerror(code));
  return agree(a->comm, code);
}
