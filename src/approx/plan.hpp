// The plan an approximator builds at init: for every particle a stencil of neighbour indices
// with (dim+1) weights each, so that value_i = sum_j w_ij f_j and grad_i,d = sum_j g_ijd f_j
// (1 + dim + dim(dim+1)/2 at order 2: the Hessian's upper triangle after the gradient).
// Particles are grouped in blocks of neighbouring particles (consecutive in a spatial order);
// each block is built independently (in parallel) into a thread's scratch, then copied into an
// exactly sized piece of the plan's arena (plan_memory.hpp) while still in cache.
#ifndef IFPM_APPROX_PLAN_HPP
#define IFPM_APPROX_PLAN_HPP

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <limits>
#include <memory>
#include <utility>
#include <vector>

#include "approx/plan_memory.hpp"
#include "neighbours/search.hpp"

namespace ifpm {

// Entries of a Hessian's upper triangle, and weights per stencil entry of a plan of this order:
// value, dim gradient components, and at order 2 the Hessian.
constexpr std::size_t hessian_components(std::size_t dim) { return dim * (dim + 1) / 2; }
constexpr std::size_t plan_components(std::size_t dim, std::size_t order) {
  return 1 + dim + (order == 2 ? hessian_components(dim) : 0);
}

// Where one thread writes its blocks' weights: a piece of the plan's arena that its blocks
// fill one after the other, so that weights are written where they stay (built in scratch and
// copied into the arena, the copy showed in a warm FPM init). A block whose
// weights outgrow the piece moves them to a new one, twice as large (1 MB to 32 MB), leaving
// the old one's tail unused: at most one block's weights per piece.
struct WeightRun {
  double *base = nullptr;
  std::size_t capacity = 0;   // doubles
  std::size_t committed = 0;  // doubles of the blocks finished in it
  std::uint64_t generation = 0;  // the arena's use it belongs to (PlanArena::generation)
  std::size_t next_bytes = std::size_t{1} << 20;
};

// The growing arrays a block is built in, before finish_block copies them, sized exactly, into
// the plan's arena (the weights excepted: see WeightRun). One per thread, reused from block to
// block and from init to init, so that building touches no fresh memory once the first block
// has grown it.
struct BlockScratch {
  std::vector<std::size_t> offsets;
  std::vector<index_t> neighbours, reference;
  WeightRun weights;
  std::vector<double> cond;
  std::vector<unsigned> flags;
};

// A row's share of the plan's weight bound from its components' sums of |weight| (in
// component order): the first sum that is not finite, else the largest.
inline double row_weight_bound(const double *component_sums, std::size_t components) {
  double bound = 0;
  for (std::size_t c = 0; c < components; ++c) {
    if (!std::isfinite(component_sums[c])) return component_sums[c];
    bound = std::max(bound, component_sums[c]);
  }
  return bound;
}

// A row's sums of |weight| per component, reduced two ways: `bound`, its share of the plan's
// weight bound (row_weight_bound), and `gradient`, the largest over the gradient components
// 1..dim (row_resolution.hpp's G; +Inf where one is not finite).
struct RowSums {
  double bound = 0, gradient = 0;
};
inline RowSums row_sums(const double *component_sums, std::size_t components, std::size_t dim) {
  double gradient = 0;
  for (std::size_t c = 1; c <= dim && c < components; ++c)
    gradient = std::isfinite(component_sums[c]) ? std::max(gradient, component_sums[c])
                                                : std::numeric_limits<double>::infinity();
  return {row_weight_bound(component_sums, components), gradient};
}

// The order in which the plan builders sum over a stencil's entries (FPM's moments, weights'
// magnitudes), in every build: entry s's term goes to partial sum s mod 4, each partial sums
// its terms in entry order from +0, and the four are combined as (p0 + p1) + (p2 + p3). The
// AVX2 builds keep the four partials in the lanes of one register, four entries per step; the
// baseline build sums the same terms in the same partials, so both give the same bits.
constexpr std::size_t sum_lanes = 4;
inline double combine_partials(const double *partial) { return (partial[0] + partial[1]) + (partial[2] + partial[3]); }

// A row's sums of |weight| per component, entry by entry in the order above, and its
// row_weight_bound: what a method gives StencilBlock::set_row_bound as it writes a row.
class RowMagnitudes {
 public:
  explicit RowMagnitudes(std::size_t components) : components_(components) {
    for (std::size_t c = 0; c < components; ++c)
      for (std::size_t l = 0; l < sum_lanes; ++l) partial_[c][l] = 0;
  }
  // Entry `slot` (its place in the order of the sums) with weights w[0..components).
  void add(std::size_t slot, const double *w) {
    for (std::size_t c = 0; c < components_; ++c) partial_[c][slot % sum_lanes] += std::fabs(w[c]);
  }
  double bound() const { return sums(0).bound; }
  // The row's sums reduced both ways (RowSums), dim its gradient components.
  RowSums sums(std::size_t dim) const {
    double component_sums[max_components];
    for (std::size_t c = 0; c < components_; ++c) component_sums[c] = combine_partials(partial_[c]);
    return row_sums(component_sums, components_, dim);
  }

 private:
  static constexpr std::size_t max_components = 1 + 3 + 6;  // plan_components(3, 2)
  std::size_t components_;
  double partial_[max_components][sum_lanes];
};

struct StencilBlock {
  std::size_t first_slot = 0, count = 0;  // target slots [first_slot, first_slot + count)
  PlanArray<std::size_t> offsets;  // stencil of target slot first_slot + k is [offsets[k], offsets[k+1])
  PlanArray<index_t> neighbours;   // stencil entries, as source slots of the spatial order
  // Differenced plans at targets that are not sources: the source slot whose value the weights
  // are relative to (the nearest). Empty when every target is its own reference.
  PlanArray<index_t> reference;
  PlanArray<double> weights;  // stride per entry: value, gradient, [Hessian]
  PlanArray<double> cond;     // per particle
  PlanArray<unsigned> flags;  // per particle, IFPM_FLAG_* bits
  // Largest sum of |weights| of one particle and component; +Inf if a weight overflowed, the
  // first such particle being slot first_slot + overflowed.
  double weight_bound = 0;
  std::size_t overflowed = 0;
  std::size_t stride = 0;

  // Before the block is built: where it grows, and the arena finish_block copies it to.
  void bind(BlockScratch &scratch, PlanArena &arena) {
    scratch_ = &scratch;
    arena_ = &arena;
  }
  // Called once before the first particle of the block, with the weights per entry
  // (plan_components()) and the expected stencil size.
  void start(std::size_t components, std::size_t expected_stencil) {
    stride = components;
    BlockScratch &s = *scratch_;
    s.offsets.assign(1, 0);
    s.neighbours.clear();
    s.reference.clear();
    weight_count_ = 0;
    if (s.weights.generation != arena_->generation()) s.weights = WeightRun{};
    s.cond.clear();
    s.flags.clear();
    s.offsets.reserve(count + 1);
    s.cond.reserve(count);
    s.flags.reserve(count);
    weight_bound = 0;
    overflowed = 0;
    row_bound_ = 0;
    s.neighbours.reserve(count * expected_stencil);
    if (s.weights.capacity - s.weights.committed < count * expected_stencil * stride)
      move_weights(count * expected_stencil * stride);
  }
  // Appends neighbour j to the current particle's stencil; returns its stride weight slots,
  // which the caller must all write.
  double *append(index_t j) { return append(&j, 1); }
  // Appends count neighbours at once; returns their count*stride weight slots, all to be written.
  double *append(const index_t *j, std::size_t count) {
    BlockScratch &s = *scratch_;
    s.neighbours.insert(s.neighbours.end(), j, j + count);
    const std::size_t more = count * stride;
    if (s.weights.capacity - s.weights.committed - weight_count_ < more) move_weights(2 * (weight_count_ + more));
    double *w = s.weights.base + s.weights.committed + weight_count_;
    weight_count_ += more;
    return w;
  }
  // The current row's row_weight_bound, which the method that writes its weights gives as it
  // writes them (RowMagnitudes), before the row is closed; a row given none (no entry) has 0.
  void set_row_bound(double bound) { row_bound_ = bound; }
  // Forgets the current row's entries and weights (a row the method writes again otherwise).
  void discard_row() {
    BlockScratch &s = *scratch_;
    s.neighbours.resize(s.offsets.back());
    weight_count_ = s.offsets.back() * stride;
    row_bound_ = 0;
  }
  // Closes the current target's stencil, whose weights are relative to source slot `ref`.
  void finish_target(double particle_cond, unsigned particle_flags, index_t ref) {
    if (scratch_->reference.empty()) scratch_->reference.reserve(count);
    scratch_->reference.push_back(ref);
    finish_particle(particle_cond, particle_flags);
  }
  // Closes the current particle's stencil.
  [[gnu::always_inline]] void finish_particle(double particle_cond, unsigned particle_flags) {
    BlockScratch &s = *scratch_;
    s.offsets.push_back(s.neighbours.size());
    s.cond.push_back(particle_cond);
    s.flags.push_back(particle_flags);
    if (std::isfinite(weight_bound)) {  // the block's bound: the first that is not finite, else the largest
      if (!std::isfinite(row_bound_)) weight_bound = row_bound_, overflowed = s.cond.size() - 1;
      else weight_bound = std::max(weight_bound, row_bound_);
    }
    row_bound_ = 0;
  }
  // Called once after the last particle: the block's arrays copied into one exactly sized
  // piece of the arena while they are still in cache.
  void finish_block() {
    BlockScratch &s = *scratch_;
    const std::size_t bytes =
        piece(s.offsets.size(), sizeof(std::size_t)) + piece(s.cond.size(), sizeof(double)) +
        piece(s.neighbours.size(), sizeof(index_t)) + piece(s.reference.size(), sizeof(index_t)) +
        piece(s.flags.size(), sizeof(unsigned));
    char *next = static_cast<char *>(arena_->allocate(bytes));
    weights = {s.weights.base + s.weights.committed, weight_count_};
    s.weights.committed += weight_count_;
    offsets = copy_to(next, s.offsets.data(), s.offsets.size());
    cond = copy_to(next, s.cond.data(), s.cond.size());
    neighbours = copy_to(next, s.neighbours.data(), s.neighbours.size());
    reference = copy_to(next, s.reference.data(), s.reference.size());
    flags = copy_to(next, s.flags.data(), s.flags.size());
    scratch_ = nullptr;
    arena_ = nullptr;
  }

 private:
  // Bytes of `count` values of `size` bytes, rounded up to keep 8-byte alignment.
  static std::size_t piece(std::size_t count, std::size_t size) { return (count * size + 7) / 8 * 8; }
  template <class T>
  static PlanArray<T> copy_to(char *&next, const T *values, std::size_t count) {
    T *to = reinterpret_cast<T *>(next);
    if (count) std::memcpy(to, values, count * sizeof(T));
    next += piece(count, sizeof(T));
    return {to, count};
  }
  // A new piece of the arena for the thread's weights, holding at least `doubles`, with this
  // block's weights so far moved into it.
  void move_weights(std::size_t doubles) {
    WeightRun &run = scratch_->weights;
    const std::size_t bytes = std::max(run.next_bytes, doubles * sizeof(double));
    auto *base = static_cast<double *>(arena_->allocate(bytes));
    if (weight_count_) std::memcpy(base, run.base + run.committed, weight_count_ * sizeof(double));
    run = {base, bytes / sizeof(double), 0, arena_->generation(), std::min(2 * run.next_bytes, largest_run)};
  }
  static constexpr std::size_t largest_run = std::size_t{32} << 20;

  BlockScratch *scratch_ = nullptr;
  PlanArena *arena_ = nullptr;
  std::size_t weight_count_ = 0;  // the block's weights so far, in scratch_->weights
  double row_bound_ = 0;  // set_row_bound's, for the row being built
};

struct Plan {
  std::size_t n = 0, dim = 0;  // n targets (the rows apply writes)
  std::size_t taylor_order = 1;  // 1, or 2: the weights carry the Hessian too
  std::size_t sources = 0;     // the values apply reads
  std::vector<index_t> order;  // source slot -> caller's index: apply gathers f in this order
  // target slot -> caller's target index; empty when the targets are the sources in `order`
  std::vector<index_t> target_order;
  const index_t *targets_order() const { return target_order.empty() ? order.data() : target_order.data(); }
  std::vector<StencilBlock> blocks;
  // Kernel methods with supports of their own: each target slot's smoothing length (before
  // any widening by FPM's repair); empty otherwise.
  std::vector<double> target_h;
  std::size_t flagged = 0;  // particles with any flag set
  // Largest sum of |weights| of one particle and component: apply's outputs are bounded by
  // max|f| (1 + 2 weight_bound), which is how apply refuses fields that would overflow.
  double weight_bound = 0;
  std::size_t entries = 0;  // total stencil entries
  std::unique_ptr<PlanArena> arena;  // where the blocks' arrays are
};

}  // namespace ifpm

#endif
