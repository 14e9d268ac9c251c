// apply's pass over a stencil block in baseline x86-64 (what the library targets), for every
// shape; the order of its sums, which every other pass follows, is apply.cpp's.
#include "approx/apply_pass.hpp"

namespace ifpm::apply_pass {
namespace {

// One pass over a block for FIELDS fields gathered as sorted_f[slot * FIELDS + c]; writes
// fields [first_field, first_field + FIELDS) of the k-field outputs. Baseline x86-64.
//
// Every pass, on every build, sums a stencil in pairs: the entries begin, begin + 2, ... into one
// partial sum and begin + 1, begin + 3, ... into another, each in entry order from +0, then the
// first partial sum plus the second (and, for the value of a differenced plan, f_ref plus that).
// The AVX-512 pass keeps the two entries of a pair in the two halves of one 512-bit register;
// the other passes follow its order, so that every pass and every field count give the same bits.
template <std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, std::size_t FIELDS, Output OUT>
void apply_block(const StencilBlock &block, const index_t *target_order, const double *sorted_f,
                 std::size_t k, std::size_t first_field, double *out, double *out2) {
  constexpr std::size_t stride = plan_components(DIM, ORDER);
  constexpr std::size_t first = first_component<DIM, OUT>(), count = summed_components<DIM, OUT>();
  for (std::size_t p = 0; p < block.count; ++p) {
    const std::size_t slot = block.first_slot + p;
    const std::size_t i = target_order[slot];  // the caller's index
    // The source the weights are relative to: the target itself in a full init.
    const std::size_t reference_slot = block.reference.empty() ? slot : block.reference[p];
    double reference[FIELDS], sum[FIELDS][count] = {}, odd_sum[FIELDS][count] = {};
    for (std::size_t c = 0; c < FIELDS; ++c)
      reference[c] = DIFFERENCED ? sorted_f[reference_slot * FIELDS + c] : 0.0;
    // Entry e's products added to partial (the even or the odd entries' sums).
    const auto add_entry = [&](std::size_t e, double(&partial)[FIELDS][count]) {
      const double *fj = &sorted_f[block.neighbours[e] * FIELDS];
      const double *w = &block.weights[e * stride + first];
      if constexpr (OUT == Output::trace) {
        const double trace = trace_weight<DIM>(w);
        for (std::size_t c = 0; c < FIELDS; ++c) partial[c][0] += trace * (fj[c] - reference[c]);
      } else {
        for (std::size_t c = 0; c < FIELDS; ++c) {
          const double difference = fj[c] - reference[c];
          for (std::size_t s = 0; s < count; ++s) partial[c][s] += w[s] * difference;
        }
      }
    };
    const std::size_t begin = block.offsets[p], end = block.offsets[p + 1];
    std::size_t e = begin;
    const std::size_t pairs_end = begin + (end - begin) / 2 * 2;
    for (; e < pairs_end; e += 2) {
      add_entry(e, sum);
      add_entry(e + 1, odd_sum);
    }
    if (e < end) add_entry(e, sum);
    for (std::size_t c = 0; c < FIELDS; ++c)
      for (std::size_t s = 0; s < count; ++s) sum[c][s] += odd_sum[c][s];
    write_target<DIM, FIELDS, OUT>(reference, sum, i, k, first_field, out, out2);
  }
}

struct Baseline {
  static constexpr std::size_t min_fields = 1;
  template <std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, std::size_t FIELDS, Output OUT>
  static constexpr BlockPass pass = &apply_block<DIM, ORDER, DIFFERENCED, FIELDS, OUT>;
};

}  // namespace

BlockPass baseline_pass(const PassShape &shape) { return select_pass<Baseline>(shape); }

}  // namespace ifpm::apply_pass
