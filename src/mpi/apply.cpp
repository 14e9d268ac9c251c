// The apply of libifpm_mpi's approximators: fields from the callers to the owners and on to
// the ghosts, libifpm's apply_many on this rank's plans, and the rows back to the callers.
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "approx_state.hpp"
#include "status.hpp"

namespace ifpm_mpi {

// Owned rows (width values each, in owned order) back to the callers, in their order.
void return_to_callers(const ifpm_mpi_approx &a, const std::vector<double> &owned_rows, int width,
                       std::vector<double> &caller_rows) {
  const RankPlan &plan = a.plan;
  std::vector<double> &send = a.buffers.back_send, &recv = a.buffers.back_received;
  send.resize(plan.owned_of_received.size() * width);
  recv.resize(plan.n_local * width);
  for (std::size_t j = 0; j < plan.owned_of_received.size(); ++j)
    std::copy(&owned_rows[plan.owned_of_received[j] * width],
              &owned_rows[(plan.owned_of_received[j] + 1) * width], &send[j * width]);
  transfer(a.comm, plan.to_owners, send.data(), recv.data(), width, true);
  caller_rows.resize(plan.n_local * width);
  for (std::size_t s = 0; s < plan.n_local; ++s)
    std::copy(&recv[s * width], &recv[(s + 1) * width], &caller_rows[plan.caller_in_send_order[s] * width]);
}

// Applies the plan to k fields, particle-major (f[i*k + c]): one exchange of k values per
// particle each way, then libifpm's apply_many (bit-equal to k applies) on the local set.
// k_may_differ: k is the caller's, to be checked the same on every rank.
int apply_plan(const ifpm_mpi_approx &a, const char *fn, std::size_t k, bool k_may_differ, const double *f,
               double *value, double *grad) {
  const RankPlan &plan = a.plan;
  const std::size_t dim = a.dim;
  int code = IFPM_SUCCESS;
  if (!a.initialised)
    code = fail(IFPM_ESTATE, "%s: rank %d: not initialised", fn, a.rank);
  else if (k == 0)
    code = fail(IFPM_EINVAL, "%s: rank %d: k is 0, at least one field is needed", fn, a.rank);
  else if (plan.n_local > 0 && f == nullptr)
    code = fail(IFPM_EINVAL, "%s: rank %d: f is NULL", fn, a.rank);
  else {
    // MPI counts are ints: k (dim + 1) doubles per particle must fit for the largest message.
    const std::size_t most =
        static_cast<std::size_t>(std::max(largest_count(plan.to_owners), largest_count(plan.halo)));
    const std::size_t int_max = static_cast<std::size_t>(std::numeric_limits<int>::max());
    if (k > int_max / (dim + 1) || most * k * (dim + 1) > int_max)
      code = fail(IFPM_EINVAL,
                  "%s: rank %d: k = %zu fields of %zu particles exceed an MPI message (2^31 - 1 values)", fn,
                  a.rank, k, most);
  }
  if (k_may_differ) {
    // k decides every message's size: a rank with another k would leave the exchanges unmatched.
    unsigned long long k_range[2] = {k, ~static_cast<unsigned long long>(k)};  // max k, ~min k
    MPI_Allreduce(MPI_IN_PLACE, k_range, 2, MPI_UNSIGNED_LONG_LONG, MPI_MAX, a.comm);
    if (code == IFPM_SUCCESS && k_range[0] != ~k_range[1])
      code = fail(IFPM_EINVAL, "%s: rank %d: k is %zu, while another rank passed %llu", fn, a.rank, k,
                  k_range[0] != k ? k_range[0] : ~k_range[1]);
  }
  for (std::size_t i = 0; code == IFPM_SUCCESS && i < plan.n_local * k; ++i)
    if (!std::isfinite(f[i]))
      // The flat index, as libifpm's ifpm_approx_apply_many() names it.
      code = fail(IFPM_EDOM, "%s: rank %d: f[%zu] is %s", fn, a.rank, i, std::isnan(f[i]) ? "NaN" : "Inf");
  if ((code = agree(a.comm, code)) != IFPM_SUCCESS) return code;

  // The caller's values to the owners, the owners' to the ghosts: k values per particle.
  const int fields = static_cast<int>(k);
  auto copy_fields = [k](const double *from, std::size_t i, double *to, std::size_t j) {
    std::copy(from + i * k, from + (i + 1) * k, to + j * k);
  };
  ApplyBuffers &buffers = a.buffers;
  std::vector<double> &send = buffers.send, &received = buffers.received, &owned_f = buffers.owned_f;
  send.resize(plan.n_local * k);
  received.resize(plan.to_owners.received * k);
  owned_f.resize(plan.owned.size() * k);
  for (std::size_t s = 0; s < plan.n_local; ++s) copy_fields(f, plan.caller_in_send_order[s], send.data(), s);
  transfer(a.comm, plan.to_owners, send.data(), received.data(), fields);
  for (std::size_t j = 0; j < plan.to_owners.received; ++j)
    copy_fields(received.data(), j, owned_f.data(), plan.owned_of_received[j]);
  send.resize(plan.halo_sends.size() * k);
  for (std::size_t s = 0; s < plan.halo_sends.size(); ++s)
    copy_fields(owned_f.data(), plan.halo_sends[s], send.data(), s);
  received.resize(plan.halo.received * k);
  transfer(a.comm, plan.halo, send.data(), received.data(), fields);
  const std::size_t npos = static_cast<std::size_t>(-1);
  std::vector<double> &local_f = buffers.local_f;
  local_f.resize(plan.local_size * k);
  for (std::size_t o = 0; o < plan.owned.size(); ++o)
    copy_fields(owned_f.data(), o, local_f.data(), plan.owned_slot[o]);
  for (std::size_t j = 0; j < plan.halo.received; ++j) {
    const std::size_t slot = plan.ghost_slot[plan.ghost_of_received[j]];
    if (slot != npos) copy_fields(received.data(), j, local_f.data(), slot);
  }

  std::vector<double> &row_value = buffers.row_value, &row_grad = buffers.row_grad;
  row_value.resize(plan.rows * k);
  row_grad.resize(plan.rows * k * dim);
  if (plan.local && ifpm_approx_apply_many(plan.local.get(), k, local_f.data(), row_value.data(),
                                           row_grad.data()) != IFPM_SUCCESS)
    code = fail(ifpm_last_errno(), "%s: rank %d: %s", fn, a.rank, ifpm_last_error());
  std::vector<double> &widened_value = buffers.widened_value, &widened_grad = buffers.widened_grad;
  if (code == IFPM_SUCCESS && plan.widened) {
    std::vector<double> &widened_f = buffers.widened_f;
    widened_f.resize(plan.widened_size * k);
    for (std::size_t o = 0; o < plan.owned.size(); ++o)
      if (plan.widened_owned_slot[o] != npos)
        copy_fields(owned_f.data(), o, widened_f.data(), plan.widened_owned_slot[o]);
    for (std::size_t j = 0; j < plan.halo.received; ++j) {
      const std::size_t slot = plan.widened_ghost_slot[plan.ghost_of_received[j]];
      if (slot != npos) copy_fields(received.data(), j, widened_f.data(), slot);
    }
    widened_value.resize(plan.widened_owned.size() * k);
    widened_grad.resize(plan.widened_owned.size() * k * dim);
    if (ifpm_approx_apply_many(plan.widened.get(), k, widened_f.data(), widened_value.data(),
                               widened_grad.data()) != IFPM_SUCCESS)
      code = fail(ifpm_last_errno(), "%s: rank %d: %s", fn, a.rank, ifpm_last_error());
  }
  if ((code = agree(a.comm, code)) != IFPM_SUCCESS) return code;
  if (plan.widened)  // the widened particles' rows, in place of the narrow plan's
    for (std::size_t r = 0; r < plan.widened_owned.size(); ++r) {
      const std::size_t row = plan.owned_slot[plan.widened_owned[r]];
      std::copy(&widened_value[r * k], &widened_value[(r + 1) * k], &row_value[row * k]);
      std::copy(&widened_grad[r * k * dim], &widened_grad[(r + 1) * k * dim], &row_grad[row * k * dim]);
    }

  // Per owned particle and field: the value, then its dim gradient components.
  const std::size_t width = k * (dim + 1);
  std::vector<double> &owned_rows = buffers.owned_rows, &caller_rows = buffers.caller_rows;
  owned_rows.resize(plan.owned.size() * width);
  for (std::size_t o = 0; o < plan.owned.size(); ++o)
    for (std::size_t c = 0; c < k; ++c) {
      const std::size_t row = plan.owned_slot[o] * k + c;
      owned_rows[o * width + c * (dim + 1)] = row_value[row];
      std::copy(&row_grad[row * dim], &row_grad[(row + 1) * dim], &owned_rows[o * width + c * (dim + 1) + 1]);
    }
  return_to_callers(a, owned_rows, static_cast<int>(width), caller_rows);
  for (std::size_t i = 0; i < plan.n_local; ++i)
    for (std::size_t c = 0; c < k; ++c) {
      const double *row = &caller_rows[i * width + c * (dim + 1)];
      if (value) value[i * k + c] = row[0];
      if (grad) std::copy(row + 1, row + 1 + dim, &grad[(i * k + c) * dim]);
    }
  return IFPM_SUCCESS;
}

}  // namespace ifpm_mpi
