// Plain SPH, the paper's baseline: f_i = sum_j f_j W(x_i - x_j) V_j and
// grad f_i = sum_j f_j gradW(x_i - x_j) V_j over all particles in the support, i itself
// included. No correction: it reproduces neither constants nor linear fields near boundaries.
// At a target that is no particle, the same sums over the sources in the support of the target.
#include <vector>

#include "approx/method.hpp"
#include "kernels/shape_lanes.hpp"
#include "kernels/shapes.hpp"

namespace {

#if IFPM_HAVE_AVX2_BUILD
// The weights of a stencil for a shape with a vector form, four entries at a time
// (kernels/shape_lanes.hpp): sph_build's loop lane by lane, so the same bits, and the row's
// weight bound with RowMagnitudes' partial sums in the lanes. Returns the bound.
template <std::size_t DIM, class Shape>
__attribute__((target("avx2"))) double sph_weights_avx2(const ifpm_particles &p, const ifpm_kernel &kernel,
                                                        const Shape &shape_of, const double *xi,
                                                        const ifpm::IndexList &stencil, double *w) {
  constexpr std::size_t m = DIM + 1;
  const ifpm::double_lanes zero = {}, lane = {0.0, 1.0, 2.0, 3.0};
  ifpm::double_lanes magnitude[m];
  for (std::size_t c = 0; c < m; ++c) magnitude[c] = zero;
  const std::size_t entries = stencil.size();
  for (std::size_t first = 0; first < entries; first += 4) {
    const std::size_t count = std::min<std::size_t>(4, entries - first);
    ifpm::double_lanes r[DIM], volume, grad[DIM], weights[m];
    ifpm::gather_offsets<DIM, true>(p, &stencil[first], count, xi, r, volume);  // x_i - x_j
    weights[0] = (kernel.norm * ifpm::shape_lanes<DIM>(kernel, shape_of, r, grad)) * volume;  // eval_in's W
    for (std::size_t d = 0; d < DIM; ++d) weights[1 + d] = (grad[d] * kernel.gradient_norm) * volume;
    const auto inside = lane < static_cast<double>(count);  // the lanes past the end repeat the last entry
#pragma GCC unroll 4
    for (std::size_t c = 0; c < m; ++c) magnitude[c] += inside ? ifpm::absolute(weights[c]) : zero;
    ifpm::store_entries<m>(weights, count, &w[first * m]);
  }
  double sums[m];
  for (std::size_t c = 0; c < m; ++c) sums[c] = ifpm::combine_lanes(magnitude[c]);
  return ifpm::row_weight_bound(sums, m);
}
#endif

template <std::size_t DIM, class Shape>
void sph_build(const ifpm::BuildInput &input, const Shape &shape_of, ifpm::StencilBlock &block) {
  const ifpm_particles &p = input.particles;
  constexpr std::size_t dim = DIM;
  block.start(dim + 1, 20);
  const bool avx2 = ifpm::use_avx2();  // decided once per process; asked once per block
  ifpm::IndexList stencil;
  for (std::size_t t = block.first_slot; t < block.first_slot + block.count; ++t) {
    const double *xi = input.target(t);
    const ifpm_kernel kernel = input.kernel_of(t);  // gather: the target's own h
    input.radius_search->within(xi, kernel.support, stencil);
    double *w = block.append(stencil.data(), stencil.size());
    bool four_at_a_time = false;  // sph_weights_avx2
#if IFPM_HAVE_AVX2_BUILD
    if constexpr (Shape::lanes) {
      four_at_a_time = avx2;
      if (avx2) block.set_row_bound(sph_weights_avx2<DIM>(p, kernel, shape_of, xi, stencil, w));
    }
#endif
    if (!four_at_a_time) {
      ifpm::RowMagnitudes magnitudes(dim + 1);
      for (std::size_t s = 0; s < stencil.size(); ++s, w += dim + 1) {
        const ifpm::index_t j = stencil[s];
        const double *xj = &p.positions[j * dim];
        double r[3], grad[3];
        for (std::size_t d = 0; d < dim; ++d) r[d] = xi[d] - xj[d];
        const double volume = p.volumes[j];
        w[0] = kernel.eval_in<DIM>(shape_of, r, grad) * volume;
        for (std::size_t d = 0; d < dim; ++d) w[1 + d] = grad[d] * volume;
        magnitudes.add(s, w);
      }
      block.set_row_bound(magnitudes.bound());
    }
    // Alone: only the target's own particle, or (a point that is no particle) nothing.
    const std::size_t alone = input.self_of(t) == ifpm::no_source ? 0 : 1;
    block.finish_particle(1.0, stencil.size() <= alone ? IFPM_FLAG_ISOLATED : IFPM_FLAG_OK);
  }
}

void sph_build_block(const ifpm::BuildInput &input, ifpm::StencilBlock &block) {
  ifpm::with_shape(input.kernel->type, [&](const auto &shape_of) {  // the shape inlined
    switch (input.particles.dim) {
      case 1: return sph_build<1>(input, shape_of, block);
      case 2: return sph_build<2>(input, shape_of, block);
      default: return sph_build<3>(input, shape_of, block);
    }
  });
}

const ifpm_approx_type sph_type = {"sph", true, false, sph_build_block};

}  // namespace

extern "C" {
IFPM_API const ifpm_approx_type *ifpm_approx_sph = &sph_type;
}
