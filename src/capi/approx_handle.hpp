// The approximator handle the C API hands out (ifpm_approx, opaque in <ifpm/ifpm_approx.h>):
// the method's state and plan (ifpm::Approximator, approx/method.hpp) and the Laplacian's cache
// (operators/laplacian.hpp). Defined here, in the layer above both, so that approx, which
// builds and applies plans, never includes operators, which are built on them.
#ifndef IFPM_CAPI_APPROX_HANDLE_HPP
#define IFPM_CAPI_APPROX_HANDLE_HPP

#include "approx/method.hpp"
#include "operators/laplacian.hpp"

struct ifpm_approx : ifpm::Approximator {
  // The sources init keeps for the Laplacian, and its stencil once built (laplacian.hpp).
  ifpm::LaplacianCache laplacian;
};

#endif
