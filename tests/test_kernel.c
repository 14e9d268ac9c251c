/* Kernels: names, values, gradients and Hessians against their closed forms from the literature,
   normalisation (integral 1 in 1D, 2D, 3D), gradient and Hessian against finite differences,
   compact support. */
#include "ifpm_test.h"

static const char *kernel_names[] = {"cubic_spline", "quintic_spline", "wendland_c2", "gaussian"};

static void test_lookup_and_properties(void **state) {
  (void)state;
  assert_ptr_equal(ifpm_kernel_type_by_name("cubic_spline"), ifpm_kernel_cubic_spline);
  assert_ptr_equal(ifpm_kernel_type_by_name("quintic_spline"), ifpm_kernel_quintic_spline);
  assert_ptr_equal(ifpm_kernel_type_by_name("wendland_c2"), ifpm_kernel_wendland_c2);
  assert_ptr_equal(ifpm_kernel_type_by_name("gaussian"), ifpm_kernel_gaussian);
  const double support_q[] = {2.0, 3.0, 2.0, 3.0};
  for (int t = 0; t < 4; ++t) {
    ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_type_by_name(kernel_names[t]), 2, 0.5);
    assert_non_null(k);
    assert_string_equal(ifpm_kernel_name(k), kernel_names[t]);
    IFPM_ASSERT_NEAR(ifpm_kernel_h(k), 0.5, 0);
    IFPM_ASSERT_NEAR(ifpm_kernel_support(k), 0.5 * support_q[t], 1e-15);
    assert_int_equal(ifpm_kernel_dim(k), 2);
    ifpm_kernel_free(k);
  }
}

/* The paper's cubic spline: W(q) = a (1 - 1.5 q^2 + 0.75 q^3), a 0.25 (2 - q)^3. */
static void test_cubic_spline_values(void **state) {
  (void)state;
  const double h = 1.7;
  const double norms[3] = {2.0 / (3.0 * h), 10.0 / (7.0 * M_PI * h * h), 1.0 / (M_PI * h * h * h)};
  for (size_t dim = 1; dim <= 3; ++dim) {
    ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, h);
    const double qs[] = {0.0, 0.3, 0.999, 1.0, 1.5, 1.999, 2.0, 2.5};
    for (int s = 0; s < 8; ++s) {
      const double q = qs[s];
      double r[3] = {0, 0, 0}, w;
      r[dim - 1] = q * h;
      IFPM_ASSERT_OK(ifpm_kernel_eval(k, r, &w, NULL));
      const double shape = q < 1 ? 1 - 1.5 * q * q + 0.75 * q * q * q
                                 : q < 2 ? 0.25 * pow(2 - q, 3) : 0.0;
      IFPM_ASSERT_NEAR(w, norms[dim - 1] * shape, 1e-14 * norms[dim - 1]);
    }
    ifpm_kernel_free(k);
  }
}

/* Each kernel against its closed form, written out here from the literature rather than from
   the library: W(r) = norm_dim * w(q) with q = |r|/h, and dW/dr = norm_dim / h * dw/dq * r/|r|.
   Points are taken along a direction off the axes (so a gradient with the wrong direction or a
   swapped component fails) at q on both sides of every break point of the piecewise shapes. */
typedef struct {
  const char *name;
  double support_q;
  double (*norm)(size_t dim, double h);
  void (*shape)(size_t dim, double q, double *w, double *dw_dq); /* 0 beyond the support */
  double (*curvature)(size_t dim, double q);                     /* d2w/dq2, 0 beyond */
} closed_form;

/* Monaghan (1992) cubic B-spline, the paper's kernel: sigma = 2/3, 10/(7 pi), 1/pi. */
static double cubic_norm(size_t dim, double h) {
  return dim == 1 ? 2.0 / (3.0 * h) : dim == 2 ? 10.0 / (7.0 * M_PI * h * h) : 1.0 / (M_PI * h * h * h);
}
static void cubic_formula(size_t dim, double q, double *w, double *dw_dq) {
  (void)dim;
  *w = q < 1 ? 1 - 1.5 * q * q + 0.75 * q * q * q : q < 2 ? 0.25 * pow(2 - q, 3) : 0.0;
  *dw_dq = q < 1 ? -3 * q + 2.25 * q * q : q < 2 ? -0.75 * pow(2 - q, 2) : 0.0;
}

static double cubic_curvature(size_t dim, double q) {
  (void)dim;
  return q < 1 ? -3 + 4.5 * q : q < 2 ? 1.5 * (2 - q) : 0.0;
}

/* Morris (1996) quintic B-spline, (3-q)^5 - 6 (2-q)^5 + 15 (1-q)^5 with each term dropped beyond
   its knot; sigma = 1/120, 7/(478 pi), 1/(120 pi) (Price 2012, Table 1; Liu & Liu 2003 print
   3/(359 pi) in 3D, which does not integrate to 1: 0.28% too large). */
static double quintic_norm(size_t dim, double h) {
  return dim == 1   ? 1.0 / (120.0 * h)
         : dim == 2 ? 7.0 / (478.0 * M_PI * h * h)
                    : 1.0 / (120.0 * M_PI * h * h * h);
}
static void quintic_formula(size_t dim, double q, double *w, double *dw_dq) {
  (void)dim;
  static const double knot[3] = {3, 2, 1}, coefficient[3] = {1, -6, 15};
  *w = 0;
  *dw_dq = 0;
  for (int t = 0; t < 3; ++t)
    if (q < knot[t]) {
      *w += coefficient[t] * pow(knot[t] - q, 5);
      *dw_dq -= 5 * coefficient[t] * pow(knot[t] - q, 4);
    }
}

static double quintic_curvature(size_t dim, double q) {
  (void)dim;
  static const double knot[3] = {3, 2, 1}, coefficient[3] = {1, -6, 15};
  double sum = 0;
  for (int t = 0; t < 3; ++t)
    if (q < knot[t]) sum += 20 * coefficient[t] * pow(knot[t] - q, 3);
  return sum;
}

/* Wendland C2 in the notation of Dehnen & Aly (2012), Table 1: support H = 2h, nu = |r|/H;
   1D (1-nu)^3 (1+3nu) with norm 5/(4H); 2D and 3D (1-nu)^4 (1+4nu) with norms 7/(pi H^2) and
   21/(2 pi H^3). Derivatives with respect to q = 2 nu. */
static double wendland_norm(size_t dim, double h) {
  const double support = 2 * h;
  return dim == 1   ? 5.0 / (4.0 * support)
         : dim == 2 ? 7.0 / (M_PI * support * support)
                    : 21.0 / (2.0 * M_PI * support * support * support);
}
static void wendland_formula(size_t dim, double q, double *w, double *dw_dq) {
  const double nu = q / 2;
  if (nu >= 1) {
    *w = *dw_dq = 0;
  } else if (dim == 1) {
    *w = pow(1 - nu, 3) * (1 + 3 * nu);
    *dw_dq = 0.5 * (-3 * pow(1 - nu, 2) * (1 + 3 * nu) + 3 * pow(1 - nu, 3)); /* = -12 nu (1-nu)^2 / 2 */
  } else {
    *w = pow(1 - nu, 4) * (1 + 4 * nu);
    *dw_dq = 0.5 * (-4 * pow(1 - nu, 3) * (1 + 4 * nu) + 4 * pow(1 - nu, 4)); /* = -20 nu (1-nu)^3 / 2 */
  }
}

/* d2/dq2 = (1/4) d2/dnu2: 1D -12 (1-nu)(1-3nu), 2D/3D -20 (1-nu)^2 (1-4nu). */
static double wendland_curvature(size_t dim, double q) {
  const double nu = q / 2;
  if (nu >= 1) return 0.0;
  return dim == 1 ? 0.25 * -12 * (1 - nu) * (1 - 3 * nu) : 0.25 * -20 * pow(1 - nu, 2) * (1 - 4 * nu);
}

/* Gaussian exp(-q^2) cut at q = 3. ifpm_kernel.h documents it as renormalised over the truncated
   ball: the untruncated norm 1/(pi^(d/2) h^d) divided by the mass inside q < 3, which is the
   regularised incomplete gamma P(d/2, 9): erf(3), 1 - e^-9, erf(3) - 6 e^-9 / sqrt(pi). */
static double gaussian_inner_mass(size_t dim) {
  return dim == 1 ? erf(3.0) : dim == 2 ? 1.0 - exp(-9.0) : erf(3.0) - 6.0 * exp(-9.0) / sqrt(M_PI);
}
static double gaussian_norm(size_t dim, double h) {
  return 1.0 / (pow(M_PI, 0.5 * (double)dim) * pow(h, (double)dim) * gaussian_inner_mass(dim));
}
static void gaussian_formula(size_t dim, double q, double *w, double *dw_dq) {
  (void)dim;
  *w = q < 3 ? exp(-q * q) : 0.0;
  *dw_dq = q < 3 ? -2 * q * exp(-q * q) : 0.0;
}

static double gaussian_curvature(size_t dim, double q) {
  (void)dim;
  return q < 3 ? (4 * q * q - 2) * exp(-q * q) : 0.0;
}

static const closed_form closed_forms[4] = {
    {"cubic_spline", 2.0, cubic_norm, cubic_formula, cubic_curvature},
    {"quintic_spline", 3.0, quintic_norm, quintic_formula, quintic_curvature},
    {"wendland_c2", 2.0, wendland_norm, wendland_formula, wendland_curvature},
    {"gaussian", 3.0, gaussian_norm, gaussian_formula, gaussian_curvature},
};

static void test_every_kernel_matches_its_closed_form(void **state) {
  (void)state;
  /* q on both sides of the knots 1, 2, 3 and at them; unit directions off the axes */
  const double qs[] = {0.0,  0.2,   0.5, 0.8,   0.999, 1.0,   1.001, 1.4,
                       1.75, 1.999, 2.0, 2.001, 2.5,   2.999, 3.0,   3.7};
  const double directions[3][3] = {{-1, 0, 0}, {0.6, -0.8, 0}, {1.0 / 3, -2.0 / 3, 2.0 / 3}};
  const double hs[2] = {0.37, 2.5};
  for (int t = 0; t < 4; ++t)
    for (size_t dim = 1; dim <= 3; ++dim)
      for (int hh = 0; hh < 2; ++hh) {
        const closed_form *c = &closed_forms[t];
        const double h = hs[hh], norm = c->norm(dim, h);
        ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_type_by_name(c->name), dim, h);
        assert_non_null(k);
        IFPM_ASSERT_REL(ifpm_kernel_support(k), c->support_q * h, 1e-15, 0);
        double peak, dummy;
        c->shape(dim, 0.0, &peak, &dummy);
        for (size_t s = 0; s < sizeof qs / sizeof *qs; ++s) {
          const double q = qs[s];
          /* The Gaussian jumps by e^-9 at q = 3, where the rounding of |r|/h picks the side
             (test_compact_support_and_symmetry checks W = 0 at the support itself). */
          if (q == 3.0 && t == 3) continue;
          double r[3] = {0, 0, 0}, w, grad[3], shape, dshape;
          for (size_t d = 0; d < dim; ++d) r[d] = q * h * directions[dim - 1][d];
          IFPM_ASSERT_OK(ifpm_kernel_eval(k, r, &w, grad));
          c->shape(dim, q, &shape, &dshape);
          /* a few eps of W(0) and of the largest slope, the scales the values are made of */
          const double value_tol = 1e-14 * norm * peak, grad_tol = 1e-13 * norm * peak / h;
          if (!(fabs(w - norm * shape) <= value_tol))
            fail_msg("%s %zuD h=%g q=%g: W = %.17g, formula %.17g", c->name, dim, h, q, w, norm * shape);
          for (size_t d = 0; d < dim; ++d) {
            const double expected = norm / h * dshape * directions[dim - 1][d];
            if (!(fabs(grad[d] - expected) <= grad_tol))
              fail_msg("%s %zuD h=%g q=%g: dW/dr_%zu = %.17g, formula %.17g", c->name, dim, h, q, d,
                       grad[d], expected);
          }
        }
        ifpm_kernel_free(k);
      }
}

/* The Hessian of a radial W(r) = norm w(|r|/h), from the closed forms, u = r/|r|:
   d2W/dr_a dr_b = norm/h^2 (w'' u_a u_b + (w'/q)(delta_ab - u_a u_b)), and norm/h^2 w''(0)
   delta_ab at r = 0. Upper triangle row by row; value and gradient must equal ifpm_kernel_eval's. */
static void test_every_hessian_matches_its_closed_form(void **state) {
  (void)state;
  /* no q nearer 0 than 1e-3: the expanded closed forms above cancel there (the library's do not) */
  const double qs[] = {0.0, 1e-3, 0.2, 0.5, 0.999, 1.0, 1.001, 1.4, 1.999, 2.0, 2.001, 2.5, 2.999, 3.7};
  const double directions[3][3] = {{-1, 0, 0}, {0.6, -0.8, 0}, {1.0 / 3, -2.0 / 3, 2.0 / 3}};
  const double hs[2] = {0.37, 2.5};
  for (int t = 0; t < 4; ++t)
    for (size_t dim = 1; dim <= 3; ++dim)
      for (int hh = 0; hh < 2; ++hh) {
        const closed_form *c = &closed_forms[t];
        const double h = hs[hh], norm = c->norm(dim, h);
        ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_type_by_name(c->name), dim, h);
        assert_non_null(k);
        const double scale = norm / (h * h) * fabs(c->curvature(dim, 0.0)); /* the peak curvature */
        for (size_t s = 0; s < sizeof qs / sizeof *qs; ++s) {
          const double q = qs[s];
          double r[3] = {0, 0, 0}, w, grad[3], hess[6], w1, grad1[3];
          for (size_t d = 0; d < dim; ++d) r[d] = q * h * directions[dim - 1][d];
          IFPM_ASSERT_OK(ifpm_kernel_eval_hessian(k, r, &w, grad, hess));
          IFPM_ASSERT_OK(ifpm_kernel_eval(k, r, &w1, grad1));
          IFPM_ASSERT_NEAR(w, w1, 0);
          for (size_t d = 0; d < dim; ++d) IFPM_ASSERT_NEAR(grad[d], grad1[d], 0);
          double shape, dshape;
          c->shape(dim, q, &shape, &dshape);
          const double curvature = c->curvature(dim, q);
          const double tangential = q > 0 ? dshape / q : curvature;
          size_t e = 0;
          for (size_t a = 0; a < dim; ++a)
            for (size_t b = a; b < dim; ++b, ++e) {
              const double ua = q > 0 ? directions[dim - 1][a] : 0, ub = q > 0 ? directions[dim - 1][b] : 0;
              const double expected =
                  norm / (h * h) * ((curvature - tangential) * ua * ub + (a == b ? tangential : 0.0));
              if (!(fabs(hess[e] - expected) <= 1e-12 * scale))
                fail_msg("%s %zuD h=%g q=%g: d2W/dr_%zu dr_%zu = %.17g, formula %.17g", c->name, dim, h, q, a,
                         b, hess[e], expected);
            }
        }
        ifpm_kernel_free(k);
      }
}

/* The Hessian against central differences of the gradient at random points in the support. */
static void test_hessian_matches_finite_differences(void **state) {
  (void)state;
  uint64_t seed = 11;
  for (int t = 0; t < 4; ++t)
    for (size_t dim = 1; dim <= 3; ++dim) {
      const double h = 0.6;
      ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_type_by_name(kernel_names[t]), dim, h);
      const double support = ifpm_kernel_support(k);
      double centre, centre_grad[3], centre_hess[6];
      IFPM_ASSERT_OK(ifpm_kernel_eval_hessian(k, (double[3]){0, 0, 0}, &centre, centre_grad, centre_hess));
      const double scale = fabs(centre_hess[0]);
      assert_true(scale > 0);
      int compared = 0;
      for (int s = 0; s < 50; ++s) {
        double r[3], hess[6];
        for (size_t d = 0; d < dim; ++d) r[d] = (2 * test_uniform(&seed) - 1) * support / sqrt((double)dim);
        IFPM_ASSERT_OK(ifpm_kernel_eval_hessian(k, r, NULL, NULL, hess));
        const double step = 1e-6 * h;
        for (size_t a = 0; a < dim; ++a) {
          double plus[3] = {r[0], r[1], r[2]}, minus[3] = {r[0], r[1], r[2]}, wp, wm, gp[3], gm[3];
          plus[a] += step;
          minus[a] -= step;
          double rp = 0, rm = 0;
          for (size_t e = 0; e < dim; ++e) { rp += plus[e] * plus[e]; rm += minus[e] * minus[e]; }
          if ((sqrt(rp) >= support) != (sqrt(rm) >= support)) continue; /* the Gaussian's jump */
          ifpm_kernel_eval(k, plus, &wp, gp);
          ifpm_kernel_eval(k, minus, &wm, gm);
          for (size_t b = a; b < dim; ++b) {
            const size_t e = a * dim - a * (a + 1) / 2 + b; /* upper triangle, row by row */
            IFPM_ASSERT_NEAR(hess[e], (gp[b] - gm[b]) / (2 * step), 1e-6 * scale);
            ++compared;
          }
        }
      }
      assert_true(compared > 40);
      ifpm_kernel_free(k);
    }
}

/* Bad input: the documented codes, nothing written. */
static void test_hessian_errors(void **state) {
  (void)state;
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, 1.0);
  double w = 7, grad[2] = {7, 7}, hess[3] = {7, 7, 7};
  assert_int_equal(ifpm_kernel_eval_hessian(NULL, (double[2]){0, 0}, &w, grad, hess), IFPM_EINVAL);
  assert_int_equal(ifpm_kernel_eval_hessian(k, NULL, &w, grad, hess), IFPM_EINVAL);
  assert_int_equal(ifpm_kernel_eval_hessian(k, (double[2]){0, 0}, &w, grad, NULL), IFPM_EINVAL);
  assert_int_equal(ifpm_kernel_eval_hessian(k, (double[2]){NAN, 0}, &w, grad, hess), IFPM_EDOM);
  IFPM_ASSERT_NEAR(w, 7, 0);
  IFPM_ASSERT_NEAR(grad[0], 7, 0);
  IFPM_ASSERT_NEAR(hess[0], 7, 0);
  ifpm_kernel_free(k);
}

/* The Gaussian's documented renormalisation is a choice a regression could undo: its centre
   value differs from the untruncated 1/(pi^(d/2) h^d) by the lost tail, 2.2e-5 relative in 1D
   (erfc 3), 1.2e-4 in 2D (e^-9) and 3D -- well above the 1e-14 the closed form is held to. */
static void test_gaussian_is_renormalised_for_the_truncation(void **state) {
  (void)state;
  const double tails[3] = {erfc(3.0), exp(-9.0), erfc(3.0) + 6.0 * exp(-9.0) / sqrt(M_PI)};
  for (size_t dim = 1; dim <= 3; ++dim) {
    ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_gaussian, dim, 1.0);
    double w;
    IFPM_ASSERT_OK(ifpm_kernel_eval(k, (double[3]){0, 0, 0}, &w, NULL));
    const double untruncated = 1.0 / pow(M_PI, 0.5 * (double)dim);
    IFPM_ASSERT_REL(w / untruncated - 1.0, tails[dim - 1] / (1.0 - tails[dim - 1]), 1e-9, 0);
    assert_true(w / untruncated - 1.0 > 2e-5);
    ifpm_kernel_free(k);
  }
}

/* Integral of W over its support by the midpoint rule in radial form. */
static double kernel_integral(const ifpm_kernel *k, size_t dim) {
  const double support = ifpm_kernel_support(k);
  const int steps = 200000;
  const double dr = support / steps;
  double sum = 0;
  for (int s = 0; s < steps; ++s) {
    const double radius = (s + 0.5) * dr;
    double r[3] = {radius, 0, 0}, w;
    ifpm_kernel_eval(k, r, &w, NULL);
    const double shell = dim == 1 ? 2.0 : dim == 2 ? 2.0 * M_PI * radius : 4.0 * M_PI * radius * radius;
    sum += w * shell * dr;
  }
  return sum;
}

static void test_normalisation(void **state) {
  (void)state;
  for (int t = 0; t < 4; ++t)
    for (size_t dim = 1; dim <= 3; ++dim) {
      ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_type_by_name(kernel_names[t]), dim, 0.8);
      const double integral = kernel_integral(k, dim);
      if (!(fabs(integral - 1.0) <= 1e-7))
        fail_msg("%s %zuD: integral %.12f", kernel_names[t], dim, integral);
      ifpm_kernel_free(k);
    }
}

/* Gradient against central differences of W at random points inside the support. */
static void test_gradient_matches_finite_differences(void **state) {
  (void)state;
  uint64_t seed = 7;
  for (int t = 0; t < 4; ++t)
    for (size_t dim = 1; dim <= 3; ++dim) {
      const double h = 0.6;
      ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_type_by_name(kernel_names[t]), dim, h);
      const double support = ifpm_kernel_support(k);
      for (int s = 0; s < 50; ++s) {
        double r[3], grad[3], w;
        for (size_t d = 0; d < dim; ++d) r[d] = (2 * test_uniform(&seed) - 1) * support / sqrt((double)dim);
        IFPM_ASSERT_OK(ifpm_kernel_eval(k, r, &w, grad));
        double scale = 0;
        ifpm_kernel_eval(k, (double[3]){0, 0, 0}, &scale, NULL);
        for (size_t d = 0; d < dim; ++d) {
          const double step = 1e-6 * h;
          double plus[3] = {r[0], r[1], r[2]}, minus[3] = {r[0], r[1], r[2]}, wp, wm;
          plus[d] += step;
          minus[d] -= step;
          ifpm_kernel_eval(k, plus, &wp, NULL);
          ifpm_kernel_eval(k, minus, &wm, NULL);
          /* The truncated Gaussian jumps by e^-9 at its cutoff: skip points that straddle it. */
          double rp = 0, rm = 0;
          for (size_t e = 0; e < dim; ++e) { rp += plus[e] * plus[e]; rm += minus[e] * minus[e]; }
          if ((sqrt(rp) >= support) != (sqrt(rm) >= support)) continue;
          IFPM_ASSERT_NEAR(grad[d], (wp - wm) / (2 * step), 1e-6 * scale / h);
        }
      }
      ifpm_kernel_free(k);
    }
}

static void test_compact_support_and_symmetry(void **state) {
  (void)state;
  for (int t = 0; t < 4; ++t) {
    ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_type_by_name(kernel_names[t]), 3, 1.0);
    const double support = ifpm_kernel_support(k);
    double w, grad[3];
    IFPM_ASSERT_OK(ifpm_kernel_eval(k, (double[3]){support, 0, 0}, &w, grad));
    IFPM_ASSERT_NEAR(w, 0.0, 0);
    IFPM_ASSERT_OK(ifpm_kernel_eval(k, (double[3]){0, 0, 1e300}, &w, grad));
    IFPM_ASSERT_NEAR(w, 0.0, 0);
    IFPM_ASSERT_NEAR(grad[2], 0.0, 0);
    IFPM_ASSERT_OK(ifpm_kernel_eval(k, (double[3]){0, 0, 0}, &w, grad));
    assert_true(w > 0);
    IFPM_ASSERT_NEAR(grad[0], 0.0, 0);
    double w1, w2, g1[3], g2[3];
    ifpm_kernel_eval(k, (double[3]){0.3, -0.2, 0.4}, &w1, g1);
    ifpm_kernel_eval(k, (double[3]){-0.3, 0.2, -0.4}, &w2, g2);
    IFPM_ASSERT_NEAR(w1, w2, 0);
    for (int d = 0; d < 3; ++d) IFPM_ASSERT_NEAR(g1[d], -g2[d], 0);
    ifpm_kernel_free(k);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_lookup_and_properties),
      cmocka_unit_test(test_cubic_spline_values),
      cmocka_unit_test(test_every_kernel_matches_its_closed_form),
      cmocka_unit_test(test_gaussian_is_renormalised_for_the_truncation),
      cmocka_unit_test(test_normalisation),
      cmocka_unit_test(test_gradient_matches_finite_differences),
      cmocka_unit_test(test_every_hessian_matches_its_closed_form),
      cmocka_unit_test(test_hessian_matches_finite_differences),
      cmocka_unit_test(test_hessian_errors),
      cmocka_unit_test(test_compact_support_and_symmetry),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
