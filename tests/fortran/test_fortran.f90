! Tests of the Fortran module ifpm: the paper's 1D tables, a 2D field (which checks the
! point-major (dim, n) gradient layout through c_loc), the type objects, the wrappers, every
! error code and scenes (from INI text and from a file, stopped by a progress callback, a
! flow). One line per case, "[       OK ] name" or "[  FAILED  ] name: why" (the cmocka format
! tools/test_summary.py counts); stop 1 if any case failed.
! Argument 1: the version the library must report.

! Counts failures and records what the error handler saw.
module test_support
  use, intrinsic :: iso_c_binding, only: c_ptr, c_int, c_double, c_size_t
  use ifpm, only: ifpm_c_string, ifpm_scene_stop
  use test_checks, only: check, check_near, case_ok, case_detail
  implicit none
  private
  public :: check, check_near, check_text, case_done, failures, handler_calls, handler_code, &
    handler_reason, record_error, stop_scene_at_step, stop_step, stop_status, progress_calls, &
    progress_step, progress_total_steps, progress_t

  integer :: failures = 0
  integer :: handler_calls = 0
  integer(c_int) :: handler_code = -1
  character(len=:), allocatable :: handler_reason

  ! What stop_scene_at_step saw, and the step after which it stops the scene.
  integer(c_size_t) :: stop_step = 0
  integer(c_int) :: stop_status = -1
  integer :: progress_calls = 0
  integer(c_size_t) :: progress_step = 0, progress_total_steps = 0
  real(c_double) :: progress_t = -1

contains

  ! The error handler: remembers the last code and message the library raised.
  subroutine record_error(reason, file, line, ifpm_errno) bind(C)
    type(c_ptr), value :: reason
    type(c_ptr), value :: file
    integer(c_int), value :: line
    integer(c_int), value :: ifpm_errno
    character(len=:), allocatable :: where

    handler_calls = handler_calls + 1
    handler_code = ifpm_errno
    handler_reason = ifpm_c_string(reason)
    ! Must say where: the library's file and line; the module's own errors (ifpm_error() from
    ! its wrappers) give its file and line 0, Fortran having no line number to give.
    where = ifpm_c_string(file)
    if (len(where) == 0 .or. (line <= 0 .and. where /= "ifpm.f90")) handler_code = -2
  end subroutine record_error

  ! A progress callback of ifpm_scene_run (ifpm_scene_progress_t) given the scene itself as user:
  ! asks it to stop after step stop_step, and records every call.
  subroutine stop_scene_at_step(step, total_steps, t, user) bind(C)
    integer(c_size_t), value :: step
    integer(c_size_t), value :: total_steps
    real(c_double), value :: t
    type(c_ptr), value :: user

    progress_calls = progress_calls + 1
    progress_step = step
    progress_total_steps = total_steps
    progress_t = t
    if (step == stop_step) stop_status = ifpm_scene_stop(user)
  end subroutine stop_scene_at_step

  subroutine check_text(text, part, what)
    character(len=*), intent(in) :: text, part, what

    call check(index(text, part) > 0, what // ": '" // text // "' lacks '" // part // "'")
  end subroutine check_text

  subroutine case_done(name)
    character(len=*), intent(in) :: name

    if (case_ok) then
      print '("[       OK ] ", a)', name
    else
      print '("[  FAILED  ] ", a, ": ", a)', name, trim(case_detail)
      failures = failures + 1
    end if
    case_ok = .true.
    case_detail = ""
  end subroutine case_done

end module test_support

program test_fortran
  use, intrinsic :: iso_c_binding
  use, intrinsic :: ieee_arithmetic, only: ieee_value, ieee_quiet_nan
  use ifpm
  use test_support
  implicit none

  ! The paper's Tables 1 and 2: ten particles of [0, 10], Voronoi volumes, cubic spline, h = 1.
  real(c_double), parameter :: paper_x(10) = [0.3770_c_double, 2.3160_c_double, &
    3.9550_c_double, 4.8890_c_double, 6.2410_c_double, 6.7910_c_double, 7.9620_c_double, &
    8.8520_c_double, 9.1330_c_double, 9.8800_c_double]
  real(c_double), parameter :: sph_of_one(10) = [0.8977_c_double, 1.2028_c_double, &
    1.1022_c_double, 1.0648_c_double, 1.0745_c_double, 1.0971_c_double, 0.9539_c_double, &
    1.0076_c_double, 0.9476_c_double, 0.5817_c_double]
  real(c_double), parameter :: sph_of_x(10) = [0.3386_c_double, 2.8021_c_double, &
    4.5517_c_double, 5.0218_c_double, 6.8541_c_double, 7.3309_c_double, 7.6692_c_double, &
    8.8754_c_double, 8.5581_c_double, 5.5330_c_double]
  ! Printed to 4 decimals: the computed value rounds to the printed one.
  real(c_double), parameter :: four_decimals = 0.5e-4_c_double
  ! FPM and IFPM reproduce linear fields up to rounding (|f| <= 10 here, and <= 4 in 2D).
  real(c_double), parameter :: rounding_1d = 1e-13_c_double
  real(c_double), parameter :: rounding_2d = 1e-12_c_double
  ! Line separator of the scene texts.
  character(len=*), parameter :: nl = new_line('a')

  type(c_funptr) :: previous_handler

  previous_handler = ifpm_set_error_handler(c_funloc(record_error))
  call check_handler_install(previous_handler)

  call test_version()
  call test_simd_path()
  call test_type_objects()
  call test_kernel_eval()
  call test_paper_sph()
  call test_paper_exact("fpm")
  call test_paper_exact("ifpm")
  call test_random_2d_fpm()
  call test_apply_many_velocity()
  call test_hessian_2d()
  call test_targets()
  call test_laplacian_quadratic()
  call test_particle_accessors()
  call test_smoothing_lengths()
  call test_periodic()
  call test_volumes_from_density()
  call test_concentration_gradient()
  call test_support_neighbours()
  call test_params()
  call test_einval_unknown_kernel()
  call test_edom_nan_position()
  call test_ebadlen_dim_mismatch()
  call test_estate_apply_before_init()
  call test_clear_forgets_the_plan()
  call test_esing_strict()
  call test_enomem()
  call test_wrapper_size_errors()
  call test_error_recorded_by_caller()
  call test_strerror()
  call test_scene_reaction_1d()
  call test_scene_heat_2d()
  call test_scene_load_file()
  call test_scene_errors()
  call test_scene_stop()
  call test_scene_flow()

  previous_handler = ifpm_set_error_handler(previous_handler)
  call check(c_associated(previous_handler, c_funloc(record_error)), &
    "ifpm_set_error_handler returns the handler it replaces")
  call case_done("error_handler_restore")

  if (failures > 0) then
    print '(i0, " case(s) failed")', failures
    stop 1
  end if

contains

  subroutine check_handler_install(previous)
    type(c_funptr), intent(in) :: previous

    call check(.not. c_associated(previous), "no error handler by default")
    call case_done("error_handler_install")
  end subroutine check_handler_install

  ! A particle set of the paper's ten points with its Voronoi volumes.
  function paper_particles() result(p)
    type(c_ptr) :: p

    p = ifpm_particles_from_f(paper_x)
    call check(c_associated(p), "ifpm_particles_from_f: " // ifpm_last_error_f())
    call check(ifpm_particles_volumes_voronoi1d(p, 0.0_c_double, 10.0_c_double) &
      == IFPM_SUCCESS, "voronoi1d: " // ifpm_last_error_f())
  end function paper_particles

  ! An initialised approximator of the given method on p (cubic spline, h = 1 in dim D).
  function planned(method, dim, h, p) result(a)
    character(len=*), intent(in) :: method
    integer, intent(in) :: dim
    real(c_double), intent(in) :: h
    type(c_ptr), intent(in) :: p
    type(c_ptr) :: a, k

    k = ifpm_kernel_alloc_f("cubic_spline", dim, h)
    call check(c_associated(k), "ifpm_kernel_alloc_f: " // ifpm_last_error_f())
    a = ifpm_approx_alloc_f(method, dim, k)
    call ifpm_kernel_free(k)  ! the approximator keeps its own copy
    call check(c_associated(a), "ifpm_approx_alloc_f: " // ifpm_last_error_f())
    call check(ifpm_approx_init(a, p) == IFPM_SUCCESS, "init: " // ifpm_last_error_f())
  end function planned

  subroutine test_version()
    character(len=64) :: expected
    integer :: length, status

    call get_command_argument(1, expected, length, status)
    call check(status == 0 .and. length > 0, "the expected version is argument 1")
    call check(ifpm_version_f() == trim(expected), &
      "ifpm_version() is '" // ifpm_version_f() // "', expected '" // trim(expected) // "'")
    call case_done("version")
  end subroutine test_version

  ! The build of the hot loops, as C names it (tests/test_simd_paths.c checks which one).
  subroutine test_simd_path()
    character(len=:), allocatable :: path

    path = ifpm_simd_path_f()
    call check(path == "baseline" .or. path == "avx2" .or. path == "avx512vl", "path '" // path // "'")
    call check(path == ifpm_c_string(ifpm_simd_path()), "the wrapper reads the C string")
    call case_done("simd_path")
  end subroutine test_simd_path

  subroutine test_type_objects()
    type(c_ptr) :: k, a

    call check(c_associated(ifpm_kernel_cubic_spline, &
      ifpm_kernel_type_by_name("cubic_spline" // c_null_char)), "cubic_spline")
    call check(c_associated(ifpm_kernel_quintic_spline, &
      ifpm_kernel_type_by_name("quintic_spline" // c_null_char)), "quintic_spline")
    call check(c_associated(ifpm_kernel_wendland_c2, &
      ifpm_kernel_type_by_name("wendland_c2" // c_null_char)), "wendland_c2")
    call check(c_associated(ifpm_kernel_gaussian, &
      ifpm_kernel_type_by_name("gaussian" // c_null_char)), "gaussian")
    call check(c_associated(ifpm_approx_sph, ifpm_approx_type_by_name("sph" // c_null_char)), &
      "sph")
    call check(c_associated(ifpm_approx_fpm, ifpm_approx_type_by_name("fpm" // c_null_char)), &
      "fpm")
    call check(c_associated(ifpm_approx_ifpm, ifpm_approx_type_by_name("ifpm" // c_null_char)), &
      "ifpm")
    call check(.not. c_associated(ifpm_kernel_gaussian, ifpm_kernel_wendland_c2), &
      "distinct kernel types")

    k = ifpm_kernel_alloc(ifpm_kernel_quintic_spline, 2_c_size_t, 0.5_c_double)
    call check(ifpm_c_string(ifpm_kernel_name(k)) == "quintic_spline", "ifpm_kernel_name")
    a = ifpm_approx_alloc(ifpm_approx_fpm, 2_c_size_t, k)
    call check(ifpm_c_string(ifpm_approx_name(a)) == "fpm", "ifpm_approx_name")
    call check(ifpm_c_string(ifpm_approx_name(c_null_ptr)) == "", "ifpm_approx_name(NULL)")
    call ifpm_approx_free(a)
    call ifpm_kernel_free(k)
    call case_done("type_objects")
  end subroutine test_type_objects

  ! Cubic spline in 1D, h = 2, at r = 1 (q = 0.5), against its formula (doc/paper.md).
  subroutine test_kernel_eval()
    real(c_double), parameter :: h = 2, r(1) = [1.0_c_double], q = 0.5_c_double
    real(c_double), parameter :: norm = 2 / (3 * h)
    real(c_double) :: w, w_alone
    real(c_double), target :: grad(1)
    type(c_ptr) :: k

    k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 1_c_size_t, h)
    call check(ifpm_kernel_dim(k) == 1, "ifpm_kernel_dim")
    call check_near([ifpm_kernel_h(k), ifpm_kernel_support(k)], [h, 2 * h], 0.0_c_double, &
      "h and support")
    call check(ifpm_kernel_eval(k, r, w, c_loc(grad)) == IFPM_SUCCESS, "eval with gradient")
    call check_near([w], [norm * (1 - 1.5_c_double * q**2 + 0.75_c_double * q**3)], &
      1e-15_c_double, "W")
    call check_near(grad, [norm * (-3 * q + 2.25_c_double * q**2) / h], 1e-15_c_double, "dW/dr")
    call check(ifpm_kernel_eval(k, r, w_alone, c_null_ptr) == IFPM_SUCCESS, "eval, grad NULL")
    call check_near([w_alone], [w], 0.0_c_double, "W without gradient")
    call check(ifpm_kernel_eval(k, [ieee_value(h, ieee_quiet_nan)], w, c_null_ptr) &
      == IFPM_EDOM, "eval at NaN is IFPM_EDOM")
    call ifpm_kernel_free(k)
    call case_done("kernel_eval")
  end subroutine test_kernel_eval

  subroutine test_paper_sph()
    type(c_ptr) :: p, a
    real(c_double) :: value(10), ones(10)
    integer(c_int) :: rc

    ones = 1
    p = paper_particles()
    a = planned("sph", 1, 1.0_c_double, p)
    call ifpm_apply_f(a, ones, value=value, rc=rc)
    call check(rc == IFPM_SUCCESS, "apply f = 1: " // ifpm_last_error_f())
    call check_near(value, sph_of_one, four_decimals, "Table 1 SPH, f = 1")
    call ifpm_apply_f(a, paper_x, value=value, rc=rc)
    call check(rc == IFPM_SUCCESS, "apply f = x: " // ifpm_last_error_f())
    call check_near(value, sph_of_x, four_decimals, "Table 2 SPH, f = x")
    call ifpm_approx_free(a)
    call ifpm_particles_free(p)
    call case_done("paper_tables_sph")
  end subroutine test_paper_sph

  ! FPM and IFPM reproduce f = 1 (value 1, gradient 0) and f = x (value x, gradient 1). IFPM
  ! flags nothing; FPM's support repair widens the supports of the first two particles, whose
  ! neighbours weigh less than a quarter of themselves (x_2 is 1.94 from x_1, at the edge of
  ! the support 2), and flags nothing else.
  subroutine test_paper_exact(method)
    character(len=*), intent(in) :: method
    type(c_ptr) :: p, a
    real(c_double) :: value(10), grad(1, 10), ones(10)
    integer(c_int) :: rc, flags(10), expected_flags(10)

    ones = 1
    p = paper_particles()
    a = planned(method, 1, 1.0_c_double, p)
    call ifpm_apply_f(a, ones, value, grad, rc)
    call check(rc == IFPM_SUCCESS, "apply f = 1: " // ifpm_last_error_f())
    call check_near(value, ones, rounding_1d, method // " f = 1, value")
    call check_near(grad(1, :), 0 * ones, rounding_1d, method // " f = 1, gradient")
    call ifpm_apply_f(a, paper_x, value, grad, rc)
    call check(rc == IFPM_SUCCESS, "apply f = x: " // ifpm_last_error_f())
    call check_near(value, paper_x, rounding_1d, method // " f = x, value")
    call check_near(grad(1, :), ones, rounding_1d, method // " f = x, gradient")
    expected_flags = IFPM_FLAG_OK
    if (method == "fpm") expected_flags(1:2) = IFPM_FLAG_SUPPORT_WIDENED
    call ifpm_diagnostics_f(a, flags=flags, rc=rc)
    call check(rc == IFPM_SUCCESS, "ifpm_diagnostics_f: " // ifpm_last_error_f())
    call check(all(flags == expected_flags), method // ": SUPPORT_WIDENED on particles 1 and 2 (fpm) only")
    call check(ifpm_approx_count_flagged(a) == count(expected_flags /= 0), "count_flagged")
    call ifpm_approx_free(a)
    call ifpm_particles_free(p)
    call case_done("paper_tables_" // method)
  end subroutine test_paper_exact

  ! FPM on 300 seeded random points of [0, 1]^2 reproduces f = 1 + 2x - 3y. The raw call with
  ! c_loc writes grad point-major, which is a Fortran (2, n) array: grad(1, i) = 2,
  ! grad(2, i) = -3; the transposed layout would fail.
  subroutine test_random_2d_fpm()
    integer, parameter :: n = 300
    real(c_double) :: x(2, n), f(n), cond(n)
    real(c_double), target :: value(n), grad(2, n)
    real(c_double) :: wrapped_value(n), wrapped_grad(2, n)
    integer(c_int) :: flags(n), rc
    integer(c_int64_t) :: seed
    type(c_ptr) :: p, a
    integer :: i

    seed = 20240601
    do i = 1, n
      x(1, i) = next_uniform(seed)
      x(2, i) = next_uniform(seed)
    end do
    f = 1 + 2 * x(1, :) - 3 * x(2, :)
    p = ifpm_particles_from_f(x)
    call check(ifpm_particles_size(p) == n, "ifpm_particles_size")
    call check(ifpm_particles_dim(p) == 2, "ifpm_particles_dim")
    call check(ifpm_particles_volumes_uniform(p, 1.0_c_double / n) == IFPM_SUCCESS, "volumes")
    ! h = 2 mean spacings: about 40 neighbours each, so no local system is degenerate.
    a = planned("fpm", 2, 2 / sqrt(real(n, c_double)), p)

    call check(ifpm_approx_apply(a, f, c_loc(value), c_loc(grad)) == IFPM_SUCCESS, &
      "raw apply: " // ifpm_last_error_f())
    call check_near(value, f, rounding_2d, "value")
    call check_near(grad(1, :), [(2.0_c_double, i = 1, n)], rounding_2d, "grad(1, :) = df/dx")
    call check_near(grad(2, :), [(-3.0_c_double, i = 1, n)], rounding_2d, "grad(2, :) = df/dy")

    call ifpm_apply_f(a, f, wrapped_value, wrapped_grad, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_apply_f: " // ifpm_last_error_f())
    call check_near(wrapped_value, value, 0.0_c_double, "ifpm_apply_f value = raw value")
    call check_near(reshape(wrapped_grad, [2 * n]), reshape(grad, [2 * n]), 0.0_c_double, &
      "ifpm_apply_f grad = raw grad")

    call ifpm_diagnostics_f(a, cond, flags, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_diagnostics_f: " // ifpm_last_error_f())
    call check(all(flags == IFPM_FLAG_OK), "no particle flagged")
    call check(ifpm_approx_count_flagged(a) == 0, "ifpm_approx_count_flagged")
    call check(all(cond >= 1 .and. cond < 1e8_c_double), "1 <= cond < COND_MAX")
    call check(ifpm_approx_size(a) == n, "ifpm_approx_size")
    call check(ifpm_approx_stencil_entries(a) > n, "ifpm_approx_stencil_entries")
    call ifpm_approx_free(a)
    call ifpm_particles_free(p)
    call case_done("random_2d_fpm_linear_field")
  end subroutine test_random_2d_fpm

  ! Order 2: FPM and IFPM give the Hessian of a quadratic, hess(3, n) = (xx, xy, yy), through
  ! ifpm_apply_hessian_f as through the raw call; a hess of the wrong shape is refused, and a
  ! plan of order 1 has no Hessian (IFPM_EINVAL).
  subroutine test_hessian_2d()
    integer, parameter :: n = 400
    real(c_double) :: x(2, n), f(n), hess(3, n), raw(3, n), wrong(2, n)
    integer(c_int) :: rc
    integer(c_int64_t) :: seed
    type(c_ptr) :: p, a, k
    integer :: i, method
    character(len=4), parameter :: methods(2) = ["fpm ", "ifpm"]

    seed = 20240607
    do i = 1, n
      x(1, i) = next_uniform(seed)
      x(2, i) = next_uniform(seed)
    end do
    f = 1 + 2 * x(1, :) - x(2, :) + 1.5_c_double * x(1, :)**2 - 0.8_c_double * x(1, :) * x(2, :) &
      + 0.6_c_double * x(2, :)**2
    p = ifpm_particles_from_f(x)
    call check(ifpm_particles_volumes_uniform(p, 1.0_c_double / n) == IFPM_SUCCESS, "volumes")
    do method = 1, 2
      ! h = 1.6 mean spacings: enough neighbours for FPM's 6 moments everywhere
      k = ifpm_kernel_alloc_f("cubic_spline", 2, 1.6_c_double / sqrt(real(n, c_double)))
      a = ifpm_approx_alloc_f(trim(methods(method)), 2, k)
      call ifpm_kernel_free(k)
      call check(ifpm_approx_init(a, p) == IFPM_SUCCESS, "init: " // ifpm_last_error_f())
      call ifpm_apply_hessian_f(a, f, hess, rc)
      call check(rc == IFPM_EINVAL, "order 1 has no Hessian")
      call check(ifpm_approx_set_param(a, IFPM_PARAM_ORDER, 2.0_c_double) == IFPM_SUCCESS, "ORDER 2")
      call check(ifpm_approx_init(a, p) == IFPM_SUCCESS, "init at order 2: " // ifpm_last_error_f())
      call ifpm_apply_hessian_f(a, f, hess, rc)
      call check(rc == IFPM_SUCCESS, "ifpm_apply_hessian_f: " // ifpm_last_error_f())
      call check_near(hess(1, :), [(3.0_c_double, i = 1, n)], 1e-8_c_double, "d2f/dx2")
      call check_near(hess(2, :), [(-0.8_c_double, i = 1, n)], 1e-8_c_double, "d2f/dxdy")
      call check_near(hess(3, :), [(1.2_c_double, i = 1, n)], 1e-8_c_double, "d2f/dy2")
      call check(ifpm_approx_apply_hessian(a, f, raw) == IFPM_SUCCESS, "raw apply_hessian")
      call check_near(reshape(raw, [3 * n]), reshape(hess, [3 * n]), 0.0_c_double, "wrapper = raw")
      wrong = 7
      call ifpm_apply_hessian_f(a, f, wrong, rc)
      call check(rc == IFPM_EBADLEN, "hess(2, n) is IFPM_EBADLEN")
      call check_text(ifpm_last_error_f(), "size(hess, 1) is 2", "names hess")
      call check_near(reshape(wrong, [2 * n]), [(7.0_c_double, i = 1, 2 * n)], 0.0_c_double, "nothing written")
      call ifpm_approx_free(a)
    end do
    call ifpm_particles_free(p)
    call case_done("hessian_2d")
  end subroutine test_hessian_2d

  ! A 2D velocity v(2, n) = (1 + 2x - 3y, 0.5 - x + 4y) through ifpm_apply_many_f: grad(d, c, i)
  ! is dv_c/dx_d (FPM is exact for linear fields), each field equals ifpm_apply_f's to the bit,
  ! and a grad of the wrong shape is refused with nothing written.
  subroutine test_apply_many_velocity()
    integer, parameter :: n = 300
    real(c_double) :: x(2, n), v(2, n), value(2, n), grad(2, 2, n), one_value(n), one_grad(2, n)
    real(c_double) :: wrong_grad(2, 3, n)
    real(c_double), parameter :: slopes(2, 2) = reshape([2.0_c_double, -3.0_c_double, &
      -1.0_c_double, 4.0_c_double], [2, 2])   ! slopes(d, c) = dv_c/dx_d
    integer(c_int) :: rc
    integer(c_int64_t) :: seed
    type(c_ptr) :: p, a
    integer :: i, c

    seed = 20240602
    do i = 1, n
      x(1, i) = next_uniform(seed)
      x(2, i) = next_uniform(seed)
    end do
    v(1, :) = 1 + 2 * x(1, :) - 3 * x(2, :)
    v(2, :) = 0.5_c_double - x(1, :) + 4 * x(2, :)
    p = ifpm_particles_from_f(x)
    call check(ifpm_particles_volumes_uniform(p, 1.0_c_double / n) == IFPM_SUCCESS, "volumes")
    a = planned("fpm", 2, 2 / sqrt(real(n, c_double)), p)
    call ifpm_apply_many_f(a, v, value, grad, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_apply_many_f: " // ifpm_last_error_f())
    do c = 1, 2
      call check_near(value(c, :), v(c, :), rounding_2d, "value of field c")
      call check_near(grad(1, c, :), [(slopes(1, c), i = 1, n)], rounding_2d, "dv_c/dx")
      call check_near(grad(2, c, :), [(slopes(2, c), i = 1, n)], rounding_2d, "dv_c/dy")
      call ifpm_apply_f(a, v(c, :), one_value, one_grad, rc)
      call check(rc == IFPM_SUCCESS, "ifpm_apply_f: " // ifpm_last_error_f())
      call check_near(one_value, value(c, :), 0.0_c_double, "field c equals a single apply (value)")
      call check_near(reshape(one_grad, [2 * n]), reshape(grad(:, c, :), [2 * n]), 0.0_c_double, &
        "field c equals a single apply (grad)")
    end do
    wrong_grad = 7
    call ifpm_apply_many_f(a, v, grad=wrong_grad, rc=rc)
    call check(rc == IFPM_EBADLEN, "grad of shape (2, 3, n) refused")
    call check_text(ifpm_last_error_f(), "grad has shape (2, 3, 300)", "the message names the shape")
    call check_near(reshape(wrong_grad, [6 * n]), [(7.0_c_double, i = 1, 6 * n)], 0.0_c_double, &
      "nothing written on failure")
    call ifpm_approx_free(a)
    call ifpm_particles_free(p)
    call case_done("apply_many_velocity_gradient")
  end subroutine test_apply_many_velocity

  ! FPM from 300 random particles at 3 targets (one outside the cloud, flagged EXTRAPOLATED):
  ! the linear field f = 1 + 2x - 3y there; and owned = 100 gives the first 100 rows of a full
  ! init to the bit.
  subroutine test_targets()
    integer, parameter :: n = 300
    real(c_double) :: x(2, n), f(n), value(3), grad(2, 3), full_value(n), owned_value(100)
    integer(c_size_t) :: rows, sources
    real(c_double), parameter :: y(2, 3) = reshape([0.5_c_double, 0.5_c_double, 0.25_c_double, &
      0.75_c_double, 1.01_c_double, 0.5_c_double], [2, 3])
    integer(c_int) :: rc, flags(3), wrong_flags(n)
    integer(c_int64_t) :: seed
    type(c_ptr) :: p, a
    integer :: i

    seed = 20240603
    do i = 1, n
      x(1, i) = next_uniform(seed)
      x(2, i) = next_uniform(seed)
    end do
    f = 1 + 2 * x(1, :) - 3 * x(2, :)
    p = ifpm_particles_from_f(x)
    call check(ifpm_particles_volumes_uniform(p, 1.0_c_double / n) == IFPM_SUCCESS, "volumes")
    a = planned("fpm", 2, 2 / sqrt(real(n, c_double)), p)
    call ifpm_apply_f(a, f, full_value, rc=rc)
    call ifpm_init_targets_f(a, p, rc, targets=y)
    call check(rc == IFPM_SUCCESS, "ifpm_init_targets_f: " // ifpm_last_error_f())
    rows = ifpm_approx_size(a)
    sources = ifpm_approx_sources(a)
    call check(rows == 3 .and. sources == n, "size 3, sources n")
    call ifpm_apply_f(a, f, value, grad, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_apply_f at targets: " // ifpm_last_error_f())
    call check_near(value, 1 + 2 * y(1, :) - 3 * y(2, :), rounding_2d, "linear field at the targets")
    call check_near(grad(1, :), [2.0_c_double, 2.0_c_double, 2.0_c_double], rounding_2d, "df/dx at the targets")
    call ifpm_diagnostics_f(a, flags=wrong_flags, rc=rc)
    call check(rc == IFPM_EBADLEN, "ifpm_diagnostics_f sizes are checked against the rows (3), not n")
    call ifpm_diagnostics_f(a, flags=flags, rc=rc)
    call check(all(flags == [0, 0, IFPM_FLAG_EXTRAPOLATED]), "only the outside target is EXTRAPOLATED")
    call ifpm_init_targets_f(a, p, rc, owned=100)
    call check(rc == IFPM_SUCCESS, "owned = 100: " // ifpm_last_error_f())
    call ifpm_apply_f(a, f, owned_value, rc=rc)
    call check_near(owned_value, full_value(1:100), 0.0_c_double, "owned rows = a full init's")
    call ifpm_init_targets_f(a, p, rc)
    call check(rc == IFPM_EINVAL, "neither targets nor owned is an error")
    call ifpm_approx_free(a)
    call ifpm_particles_free(p)
    call case_done("targets_and_owned_first")
  end subroutine test_targets

  ! FPM's positive-stencil Laplacian (the default) of f = x^2 + 3y^2 - xy on an 11 x 11 grid of
  ! the unit square: 2 + 6 = 8 at every row flagged consistent (all 2 spacings in from the faces),
  ! to 1e-9 relative; the owned-first rows are a full init's; sizes and state are checked.
  subroutine test_laplacian_quadratic()
    integer, parameter :: side = 11, n = side * side
    real(c_double) :: x(2, n), f(n), lap(n), owned_lap(60), short_lap(n - 1)
    real(c_double), target :: diagonal(n)
    integer(c_int), target :: flags(n)
    integer(c_int) :: rc
    type(c_ptr) :: p, a, k
    integer :: i
    logical :: interior

    do i = 1, n
      x(1, i) = real(mod(i - 1, side), c_double) / (side - 1)
      x(2, i) = real((i - 1) / side, c_double) / (side - 1)
    end do
    f = x(1, :)**2 + 3 * x(2, :)**2 - x(1, :) * x(2, :)
    p = ifpm_particles_from_f(x)
    call check(ifpm_particles_volumes_uniform(p, 1.0_c_double / n) == IFPM_SUCCESS, "volumes")
    k = ifpm_kernel_alloc_f("cubic_spline", 2, 0.12_c_double)
    a = ifpm_approx_alloc_f("fpm", 2, k)
    call ifpm_kernel_free(k)
    call ifpm_apply_laplacian_f(a, f, lap, rc)
    call check(rc == IFPM_ESTATE, "ifpm_apply_laplacian_f before init is IFPM_ESTATE")
    call check(ifpm_approx_set_param(a, IFPM_PARAM_LAPLACIAN, real(IFPM_LAPLACIAN_HESSIAN_TRACE, c_double)) &
      == IFPM_EINVAL, "HESSIAN_TRACE at order 1 is IFPM_EINVAL")
    call check(ifpm_approx_init(a, p) == IFPM_SUCCESS, "init: " // ifpm_last_error_f())
    call ifpm_apply_laplacian_f(a, f, short_lap, rc)
    call check(rc == IFPM_EBADLEN, "size(lap) is checked")
    call ifpm_apply_laplacian_f(a, f, lap, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_apply_laplacian_f: " // ifpm_last_error_f())
    call check(ifpm_approx_laplacian_diagnostics(a, c_loc(diagonal), c_loc(flags)) == IFPM_SUCCESS, &
      "ifpm_approx_laplacian_diagnostics")
    do i = 1, n
      interior = minval([x(:, i), 1 - x(:, i)]) >= 0.2_c_double - 1e-12_c_double
      if (interior) call check(flags(i) == 0, "consistent 2 spacings in")
      if (flags(i) == 0) call check_near([lap(i)], [8.0_c_double], 8e-9_c_double, "lap of a quadratic")
      call check(diagonal(i) > 0, "a positive diagonal")
    end do
    call ifpm_init_targets_f(a, p, rc, owned=60)
    call check(rc == IFPM_SUCCESS, "owned = 60: " // ifpm_last_error_f())
    call ifpm_apply_laplacian_f(a, f, owned_lap, rc)
    call check(rc == IFPM_SUCCESS, "owned-first Laplacian: " // ifpm_last_error_f())
    call check_near(owned_lap, lap(1:60), 0.0_c_double, "owned rows = a full init's")
    call ifpm_approx_free(a)
    call ifpm_particles_free(p)
    call case_done("laplacian_quadratic")
  end subroutine test_laplacian_quadratic

  ! Park and Miller's minimal standard generator: the same points with every compiler.
  function next_uniform(seed) result(u)
    integer(c_int64_t), intent(inout) :: seed
    real(c_double) :: u

    seed = modulo(16807_c_int64_t * seed, 2147483647_c_int64_t)
    u = real(seed, c_double) / 2147483647.0_c_double
  end function next_uniform

  ! The set's own arrays, read through c_f_pointer, are the positions given and the Voronoi
  ! lengths of the paper (V_1 = (x_1 + x_2)/2, V_10 = 10 - (x_9 + x_10)/2).
  subroutine test_particle_accessors()
    type(c_ptr) :: p
    real(c_double), pointer :: positions(:, :), volumes(:)

    p = paper_particles()
    call c_f_pointer(ifpm_particles_positions(p), positions, [1, 10])
    call c_f_pointer(ifpm_particles_volumes(p), volumes, [10])
    call check_near(positions(1, :), paper_x, 0.0_c_double, "positions")
    call check_near([volumes(1), volumes(10)], [(paper_x(1) + paper_x(2)) / 2, &
      10 - (paper_x(9) + paper_x(10)) / 2], 1e-15_c_double, "Voronoi volumes")
    call ifpm_particles_free(p)
    call check(.not. c_associated(ifpm_particles_positions(c_null_ptr)), "positions(NULL)")
    call case_done("particle_accessors")
  end subroutine test_particle_accessors

  ! Smoothing lengths through the wrapper and the raw call, read back through c_f_pointer; a
  ! bad entry is IFPM_EDOM naming its index (from 0) and changes nothing; h left out removes them.
  subroutine test_smoothing_lengths()
    integer, parameter :: n = 6
    real(c_double), parameter :: x(2, n) = reshape([0.0_c_double, 0.0_c_double, 0.1_c_double, &
      0.0_c_double, 0.2_c_double, 0.0_c_double, 0.0_c_double, 0.1_c_double, 0.1_c_double, &
      0.1_c_double, 0.2_c_double, 0.1_c_double], [2, n])
    real(c_double), target :: h(n), raw_h(n)
    real(c_double) :: bad_h(n), short_h(n - 1)
    real(c_double), pointer :: stored(:)
    type(c_ptr) :: p
    integer :: i

    p = ifpm_particles_from_f(x)
    call check(.not. c_associated(ifpm_particles_smoothing_lengths(p)), "none until set")
    h = [(0.1_c_double + 0.02_c_double * i, i = 1, n)]
    call check(ifpm_particles_set_smoothing_lengths_f(p, h) == IFPM_SUCCESS, &
      "ifpm_particles_set_smoothing_lengths_f: " // ifpm_last_error_f())
    call check(c_associated(ifpm_particles_smoothing_lengths(p)), "set")
    call c_f_pointer(ifpm_particles_smoothing_lengths(p), stored, [n])
    call check_near(stored, h, 0.0_c_double, "read back")
    h(1) = 7  ! the set keeps a copy
    call c_f_pointer(ifpm_particles_smoothing_lengths(p), stored, [n])
    call check_near(stored(1:1), [0.1_c_double + 0.02_c_double], 0.0_c_double, "a copy")
    raw_h = 0.25_c_double
    call check(ifpm_particles_set_smoothing_lengths(p, c_loc(raw_h)) == IFPM_SUCCESS, "raw call")
    call c_f_pointer(ifpm_particles_smoothing_lengths(p), stored, [n])
    call check_near(stored, raw_h, 0.0_c_double, "read back after the raw call")

    bad_h = 0.3_c_double
    bad_h(4) = -1
    handler_code = -1
    call check(ifpm_particles_set_smoothing_lengths_f(p, bad_h) == IFPM_EDOM, "h < 0 is IFPM_EDOM")
    call check(handler_code == IFPM_EDOM, "the handler saw IFPM_EDOM")
    call check_text(ifpm_last_error_f(), "ifpm_particles_set_smoothing_lengths: h[3] is -1", &
      "the message names the entry")
    bad_h(4) = ieee_value(1.0_c_double, ieee_quiet_nan)
    call check(ifpm_particles_set_smoothing_lengths_f(p, bad_h) == IFPM_EDOM, "NaN is IFPM_EDOM")
    call check_text(ifpm_last_error_f(), "h[3] is nan", "the message names the entry")
    call check(ifpm_particles_set_smoothing_lengths_f(p, short_h) == IFPM_EBADLEN, &
      "size(h) = 5 is IFPM_EBADLEN")
    call check_text(ifpm_last_error_f(), "size(h) is 5, must be 6", "the message names h")
    call c_f_pointer(ifpm_particles_smoothing_lengths(p), stored, [n])
    call check_near(stored, raw_h, 0.0_c_double, "unchanged on failure")

    call check(ifpm_particles_set_smoothing_lengths_f(p) == IFPM_SUCCESS, "h left out removes them")
    call check(.not. c_associated(ifpm_particles_smoothing_lengths(p)), "removed")
    call check(ifpm_particles_set_smoothing_lengths(p, c_null_ptr) == IFPM_SUCCESS, "removing none")
    call check(ifpm_particles_set_smoothing_lengths_f(c_null_ptr, h) == IFPM_EINVAL, "NULL set")
    call check(.not. c_associated(ifpm_particles_smoothing_lengths(c_null_ptr)), "lengths(NULL)")
    call ifpm_particles_free(p)
    call case_done("smoothing_lengths")
  end subroutine test_smoothing_lengths

  ! A periodic 1D set of 16 points spacing 1/16 on [0, 1): positions outside are taken into the
  ! box, and FPM's value of cos(2 pi x) at x = 0 (its neighbours across the wrap) is the one at
  ! x = 1/2 (inside), 1 and -1 to the same digits; the wrapper refuses sizes other than dim.
  subroutine test_periodic()
    integer, parameter :: n = 16
    real(c_double) :: x(1, n), f(n), value(n)
    real(c_double), pointer :: stored(:)
    real(c_double), target :: lo(1), hi(1), got_lo(1), got_hi(1)
    type(c_ptr) :: p, a
    integer :: i
    integer(c_int) :: rc

    do i = 1, n
      x(1, i) = real(i - 1, c_double) / n
    end do
    x(1, 2) = x(1, 2) + 3  ! three periods out
    p = ifpm_particles_from_f(x)
    call check(ifpm_particles_volumes_uniform(p, 1.0_c_double / n) == IFPM_SUCCESS, "volumes")
    lo = 0
    hi = 1
    call check(ifpm_particles_set_periodic_f(p, [.true.], lo, hi) == IFPM_SUCCESS, &
      "ifpm_particles_set_periodic_f: " // ifpm_last_error_f())
    call check(ifpm_particles_periodic(p, c_loc(got_lo), c_loc(got_hi)) == 1, "axis 0 periodic")
    call check_near(got_hi, hi, 0.0_c_double, "hi read back")
    call c_f_pointer(ifpm_particles_positions(p), stored, [n])
    call check_near(stored(2:2), [1.0_c_double / n], 1e-15_c_double, "taken into [0, 1)")
    a = planned("fpm", 1, 1.2_c_double / n, p)
    f = cos(2 * acos(-1.0_c_double) * stored)
    call ifpm_apply_f(a, f, value=value, rc=rc)
    call check(rc == IFPM_SUCCESS, "apply: " // ifpm_last_error_f())
    call check_near(value(1:1) + value(9:9), [0.0_c_double], 1e-12_c_double, "f(0) + f(1/2) = 0 across the wrap")
    call check(ifpm_particles_set_periodic_f(p, [.true., .false.], lo, hi) == IFPM_EBADLEN, &
      "two axes for a 1D set is IFPM_EBADLEN")
    call check_text(ifpm_last_error_f(), "must have dim = 1", "the message says why")
    hi = -1
    call check(ifpm_particles_set_periodic_f(p, [.true.], lo, hi) == IFPM_EINVAL, "lo >= hi is IFPM_EINVAL")
    call check_text(ifpm_last_error_f(), "axis 0", "the message names the axis")
    call check(ifpm_particles_set_periodic_f(p, [.false.]) == IFPM_SUCCESS, "none periodic, no bounds")
    call check(ifpm_particles_periodic(p, c_null_ptr, c_null_ptr) == 0, "removed")
    call ifpm_approx_free(a)
    call ifpm_particles_free(p)
    call case_done("periodic")
  end subroutine test_periodic

  ! Volumes from the number density on an 11 x 11 grid of spacing 0.1, h = 0.1: every volume is
  ! 1 / sum_j W(x_i - x_j; h), recomputed here from the cubic spline's formula, and at least two
  ! spacings in from the faces (a full support) within 1e-3 of the cell area 0.01 (measured
  ! 8.6e-4: the kernel's discrete normalisation error); at the faces, with part of the support
  ! outside, the volumes are larger (measured 1.42 cells at a corner).
  subroutine test_volumes_from_density()
    integer, parameter :: side = 11, n = side * side
    real(c_double), parameter :: spacing = 0.1_c_double, h = 0.1_c_double
    real(c_double) :: x(2, n), expected(n), density, q
    real(c_double), pointer :: volumes(:)
    type(c_ptr) :: p, k, k_1d
    integer :: i, j
    logical :: full_support

    do i = 1, n
      x(1, i) = spacing * mod(i - 1, side)
      x(2, i) = spacing * ((i - 1) / side)
    end do
    do i = 1, n
      density = 0
      do j = 1, n
        q = norm2(x(:, i) - x(:, j)) / h
        if (q < 1) then
          density = density + 1 - 1.5_c_double * q**2 + 0.75_c_double * q**3
        else if (q < 2) then
          density = density + 0.25_c_double * (2 - q)**3
        end if
      end do
      expected(i) = 1 / (10 / (7 * acos(-1.0_c_double) * h**2) * density)
    end do
    p = ifpm_particles_from_f(x)
    k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2_c_size_t, h)
    call check(ifpm_particles_volumes_from_density(p, k) == IFPM_SUCCESS, &
      "ifpm_particles_volumes_from_density: " // ifpm_last_error_f())
    call c_f_pointer(ifpm_particles_volumes(p), volumes, [n])
    call check_near(volumes / expected, [(1.0_c_double, i = 1, n)], 1e-14_c_double, &
      "V_i = 1 / sum_j W(x_i - x_j; h), relative")
    do i = 1, n
      full_support = minval([x(:, i), 1 - x(:, i)]) >= 2 * spacing - 1e-12_c_double
      if (full_support) call check_near([volumes(i) / spacing**2], [1.0_c_double], 1e-3_c_double, &
        "a cell's area with a full support")
    end do
    call check(volumes(1) > 1.3_c_double * spacing**2 .and. volumes(1) < 1.5_c_double * spacing**2, &
      "the corner: about 1.42 cells")
    ! a kernel of another dimension: IFPM_EBADLEN, nothing written
    k_1d = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 1_c_size_t, h)
    call check(ifpm_particles_volumes_uniform(p, 1.0_c_double) == IFPM_SUCCESS, "volumes 1")
    call check(ifpm_particles_volumes_from_density(p, k_1d) == IFPM_EBADLEN, "a 1D kernel is IFPM_EBADLEN")
    call check_text(ifpm_last_error_f(), "kernel has dim 1, particles 2", "the message names the dims")
    call c_f_pointer(ifpm_particles_volumes(p), volumes, [n])
    call check_near(volumes, [(1.0_c_double, i = 1, n)], 0.0_c_double, "nothing written")
    call check(ifpm_particles_volumes_from_density(p, c_null_ptr) == IFPM_EINVAL, "NULL kernel")
    call ifpm_kernel_free(k_1d)
    call ifpm_kernel_free(k)
    call ifpm_particles_free(p)
    call case_done("volumes_from_density")
  end subroutine test_volumes_from_density

  ! The concentration gradient of particle shifting on a periodic 16 x 16 lattice of the unit
  ! square (volumes 1/256, cubic spline, h = 1.2 spacings): 0 at every particle, the sums being
  ! symmetric; one particle moved 0.3 spacing along x gets a gradient towards the neighbour it
  ! approached, so that the shift -D grad C takes it back, and that neighbour one towards it,
  ! which pushes it away. The wrapper checks the shape; nothing is written on failure.
  subroutine test_concentration_gradient()
    integer, parameter :: side = 16, n = side * side
    real(c_double), parameter :: spacing = 1.0_c_double / side
    real(c_double) :: x(2, n), grad(2, n), short(2, n - 1), wide(3, n)
    real(c_double), target :: lo(2), hi(2)
    type(c_ptr) :: p, k, k_1d
    integer(c_int) :: rc
    integer :: i, moved, approached

    do i = 1, n
      x(1, i) = spacing * mod(i - 1, side)
      x(2, i) = spacing * ((i - 1) / side)
    end do
    p = ifpm_particles_from_f(x)
    call check(ifpm_particles_volumes_uniform(p, 1.0_c_double / n) == IFPM_SUCCESS, "volumes")
    lo = 0
    hi = 1
    call check(ifpm_particles_set_periodic_f(p, [.true., .true.], lo, hi) == IFPM_SUCCESS, &
      "ifpm_particles_set_periodic_f: " // ifpm_last_error_f())
    k = ifpm_kernel_alloc_f("cubic_spline", 2, 1.2_c_double * spacing)
    call ifpm_particles_concentration_gradient_f(p, k, spacing, grad, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_particles_concentration_gradient_f: " // ifpm_last_error_f())
    call check_near(reshape(grad, [2 * n]), [(0.0_c_double, i = 1, 2 * n)], 1e-12_c_double, &
      "grad C on the lattice")

    ! Particle (5, 5), away from the faces, towards (6, 5), its neighbour along +x.
    moved = 4 * side + 5
    approached = moved + 1
    x(1, moved) = x(1, moved) + 0.3_c_double * spacing
    call check(ifpm_particles_set_positions(p, x) == IFPM_SUCCESS, "move one particle")
    call ifpm_particles_concentration_gradient_f(p, k, spacing, grad, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_particles_concentration_gradient_f: " // ifpm_last_error_f())
    call check(grad(1, moved) > 0, "the moved particle's shift -D grad C points back along -x")
    call check(grad(1, approached) < 0, "the approached neighbour's shift points away, along +x")
    call check_near([grad(2, moved), grad(2, approached)], [0.0_c_double, 0.0_c_double], &
      1e-12_c_double, "no y component on the row of the move")

    grad = -7
    call ifpm_particles_concentration_gradient_f(p, k, 0.0_c_double, grad, rc)
    call check(rc == IFPM_EINVAL, "spacing 0 is IFPM_EINVAL")
    call check_text(ifpm_last_error_f(), "spacing", "the message names spacing")
    call check_near(reshape(grad, [2 * n]), [(-7.0_c_double, i = 1, 2 * n)], 0.0_c_double, &
      "nothing written on failure")
    k_1d = ifpm_kernel_alloc_f("cubic_spline", 1, 1.2_c_double * spacing)
    call ifpm_particles_concentration_gradient_f(p, k_1d, spacing, grad, rc)
    call check(rc == IFPM_EBADLEN, "a 1D kernel is IFPM_EBADLEN")
    call check_text(ifpm_last_error_f(), "kernel has dim 1, particles 2", "the message names the dims")
    call ifpm_particles_concentration_gradient_f(p, k, spacing, short, rc)
    call check(rc == IFPM_EBADLEN, "size(grad, 2) = n - 1 is IFPM_EBADLEN")
    call check_text(ifpm_last_error_f(), "size(grad, 2) is 255, must be 256", "names grad")
    call ifpm_particles_concentration_gradient_f(p, k, spacing, wide, rc)
    call check(rc == IFPM_EBADLEN, "size(grad, 1) = 3 is IFPM_EBADLEN")
    call check_text(ifpm_last_error_f(), "size(grad, 1) is 3, must be the dimension 2", "names grad")
    call ifpm_particles_concentration_gradient_f(c_null_ptr, k, spacing, grad, rc)
    call check(rc == IFPM_EINVAL, "a NULL set is IFPM_EINVAL")
    call check_near(reshape(grad, [2 * n]), [(-7.0_c_double, i = 1, 2 * n)], 0.0_c_double, &
      "nothing written on failure")
    call ifpm_kernel_free(k_1d)
    call ifpm_kernel_free(k)
    call ifpm_particles_free(p)
    call case_done("concentration_gradient")
  end subroutine test_concentration_gradient

  ! FPM with supports from the 9th nearest neighbour on 300 seeded random points reproduces
  ! f = 1 + 2x - 3y whatever the kernel's h (here 1000 times too large); and k > n - 1 is an
  ! error of init.
  subroutine test_support_neighbours()
    integer, parameter :: n = 300
    real(c_double) :: x(2, n), f(n), value(n), grad(2, n)
    integer(c_int) :: rc, flags(n)
    integer(c_int64_t) :: seed
    type(c_ptr) :: p, a, k
    integer :: i

    seed = 20240608
    do i = 1, n
      x(1, i) = next_uniform(seed)
      x(2, i) = next_uniform(seed)
    end do
    f = 1 + 2 * x(1, :) - 3 * x(2, :)
    p = ifpm_particles_from_f(x)
    call check(ifpm_particles_volumes_uniform(p, 1.0_c_double / n) == IFPM_SUCCESS, "volumes")
    k = ifpm_kernel_alloc_f("cubic_spline", 2, 100.0_c_double)
    a = ifpm_approx_alloc_f("fpm", 2, k)
    call ifpm_kernel_free(k)
    call check(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, 9.0_c_double) == IFPM_SUCCESS, &
      "SUPPORT_NEIGHBOURS = 9")
    call check(ifpm_approx_init(a, p) == IFPM_SUCCESS, "init: " // ifpm_last_error_f())
    call ifpm_apply_f(a, f, value, grad, rc)
    call check(rc == IFPM_SUCCESS, "apply: " // ifpm_last_error_f())
    call check_near(value, f, rounding_2d, "value")
    call check_near(grad(1, :), [(2.0_c_double, i = 1, n)], rounding_2d, "df/dx")
    call check_near(grad(2, :), [(-3.0_c_double, i = 1, n)], rounding_2d, "df/dy")
    call ifpm_diagnostics_f(a, flags=flags, rc=rc)
    call check(all(flags == IFPM_FLAG_OK .or. flags == IFPM_FLAG_SUPPORT_WIDENED), &
      "at most widened, never a fallback")
    ! Supports of about 9 * 1.5^2 = 20 particles (measured 5768 entries, 19.2 a row, none
    ! widened), where the kernel's h would put all n in every one.
    call check(ifpm_approx_stencil_entries(a) < 25 * n, "supports from the 9th neighbour, not the kernel's h")
    call check(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, real(n, c_double)) == IFPM_SUCCESS, &
      "SUPPORT_NEIGHBOURS = n")
    call check(ifpm_approx_init(a, p) == IFPM_EINVAL, "k = n > n - 1 is IFPM_EINVAL at init")
    call check_text(ifpm_last_error_f(), "SUPPORT_NEIGHBOURS = 300, but there are only 299 other particles", &
      "the message says why")
    call ifpm_approx_free(a)
    call ifpm_particles_free(p)
    call case_done("support_neighbours")
  end subroutine test_support_neighbours

  subroutine test_params()
    type(c_ptr) :: a
    real(c_double) :: value

    a = ifpm_approx_alloc(ifpm_approx_ifpm, 1_c_size_t, c_null_ptr)
    call check(ifpm_approx_get_param(a, IFPM_PARAM_COND_MAX, value) == IFPM_SUCCESS, "get")
    call check_near([value], [1e8_c_double], 0.0_c_double, "default COND_MAX")
    call check(ifpm_approx_set_param(a, IFPM_PARAM_COND_MAX, 1e6_c_double) == IFPM_SUCCESS, &
      "set COND_MAX")
    call check(ifpm_approx_get_param(a, IFPM_PARAM_COND_MAX, value) == IFPM_SUCCESS, "get")
    call check_near([value], [1e6_c_double], 0.0_c_double, "COND_MAX set")
    call check(ifpm_approx_set_param(a, IFPM_PARAM_STRICT, 2.0_c_double) == IFPM_EINVAL, &
      "STRICT = 2 is IFPM_EINVAL")
    call check_text(ifpm_last_error_f(), "STRICT", "the message names the parameter")
    call check(ifpm_approx_set_param(a, 99_c_int, 1.0_c_double) == IFPM_EINVAL, &
      "unknown key is IFPM_EINVAL")
    call check(ifpm_approx_get_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, value) == IFPM_SUCCESS, "get")
    call check_near([value], [0.0_c_double], 0.0_c_double, "default SUPPORT_NEIGHBOURS")
    call check(ifpm_approx_get_param(a, IFPM_PARAM_SUPPORT_FACTOR, value) == IFPM_SUCCESS, "get")
    call check_near([value], [1.5_c_double], 0.0_c_double, "default SUPPORT_FACTOR")
    call check(ifpm_approx_get_param(a, IFPM_PARAM_SUPPORT_REPAIR, value) == IFPM_SUCCESS, "get")
    call check_near([value], [1.0_c_double], 0.0_c_double, "default SUPPORT_REPAIR")
    call check(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, 9.0_c_double) == IFPM_SUCCESS, &
      "SUPPORT_NEIGHBOURS = 9")
    call check(ifpm_approx_get_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, value) == IFPM_SUCCESS, "get")
    call check_near([value], [9.0_c_double], 0.0_c_double, "SUPPORT_NEIGHBOURS set")
    call check(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, 2.5_c_double) == IFPM_EINVAL, &
      "SUPPORT_NEIGHBOURS = 2.5 is IFPM_EINVAL")
    call check_text(ifpm_last_error_f(), "SUPPORT_NEIGHBOURS = 2.5", "the message names the parameter")
    call check(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_FACTOR, 1.0_c_double) == IFPM_EINVAL, &
      "SUPPORT_FACTOR = 1 is IFPM_EINVAL")
    call check(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_REPAIR, 2.0_c_double) == IFPM_EINVAL, &
      "SUPPORT_REPAIR = 2 is IFPM_EINVAL")
    call ifpm_approx_free(a)
    call case_done("params")
  end subroutine test_params

  subroutine test_einval_unknown_kernel()
    type(c_ptr) :: kernel_type

    handler_code = -1
    kernel_type = ifpm_kernel_type_by_name("no_such_kernel" // c_null_char)
    call check(.not. c_associated(kernel_type), "unknown name gives c_null_ptr")
    call check(handler_code == IFPM_EINVAL, "the handler saw IFPM_EINVAL")
    call check_text(ifpm_last_error_f(), "no_such_kernel", "ifpm_last_error")
    call check(handler_reason == ifpm_last_error_f(), "handler reason = ifpm_last_error")
    call check(.not. c_associated(ifpm_kernel_alloc_f("no_such_kernel", 1, 1.0_c_double)), &
      "ifpm_kernel_alloc_f with an unknown name gives c_null_ptr")
    call check(.not. c_associated(ifpm_particles_alloc(4_c_size_t, 10_c_size_t)), "dim 4")
    call check(handler_code == IFPM_EINVAL, "dim 4 is IFPM_EINVAL")
    call check_text(ifpm_last_error_f(), "dim", "the message names dim")
    call case_done("einval")
  end subroutine test_einval_unknown_kernel

  ! A NaN coordinate: particle 4 (index 3 from 0), coordinate y (1 from 0) of a 2D set.
  subroutine test_edom_nan_position()
    real(c_double) :: x(2, 5)
    type(c_ptr) :: p

    x = 1
    x(2, 4) = ieee_value(1.0_c_double, ieee_quiet_nan)
    p = ifpm_particles_alloc(2_c_size_t, 5_c_size_t)
    call check(ifpm_particles_set_positions(p, x) == IFPM_EDOM, "NaN position is IFPM_EDOM")
    ! The message names x and the entry as dim*i+d, x[2*3+1] (i and d from 0).
    call check_text(ifpm_last_error_f(), "ifpm_particles_set_positions: x[2*3+1] is NaN", &
      "the message names x and the index")
    call check(ifpm_particles_volumes_uniform(p, -1.0_c_double) == IFPM_EDOM, &
      "negative volume is IFPM_EDOM")
    call ifpm_particles_free(p)
    call check(.not. c_associated(ifpm_particles_from_f(x)), "ifpm_particles_from_f refuses NaN")
    call case_done("edom")
  end subroutine test_edom_nan_position

  subroutine test_ebadlen_dim_mismatch()
    type(c_ptr) :: k, a, p

    handler_code = -1
    k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 1_c_size_t, 1.0_c_double)
    a = ifpm_approx_alloc(ifpm_approx_fpm, 2_c_size_t, k)
    call check(.not. c_associated(a), "1D kernel, 2D approximator gives c_null_ptr")
    call check(handler_code == IFPM_EBADLEN, "the handler saw IFPM_EBADLEN")
    call check_text(ifpm_last_error_f(), "kernel", "the message names the kernel")
    a = ifpm_approx_alloc(ifpm_approx_fpm, 1_c_size_t, k)
    p = ifpm_particles_alloc(2_c_size_t, 4_c_size_t)
    call check(ifpm_approx_init(a, p) == IFPM_EBADLEN, "2D particles, 1D approximator")
    call ifpm_particles_free(p)
    call ifpm_approx_free(a)
    call ifpm_kernel_free(k)
    call case_done("ebadlen")
  end subroutine test_ebadlen_dim_mismatch

  subroutine test_estate_apply_before_init()
    type(c_ptr) :: a
    real(c_double), target :: value(3)
    real(c_double) :: cond(3)
    integer(c_int) :: rc

    a = ifpm_approx_alloc(ifpm_approx_ifpm, 1_c_size_t, c_null_ptr)
    call check(ifpm_approx_apply(a, [1.0_c_double, 2.0_c_double, 3.0_c_double], c_loc(value), &
      c_null_ptr) == IFPM_ESTATE, "raw apply before init is IFPM_ESTATE")
    call check_text(ifpm_last_error_f(), "before", "the message says why")
    call ifpm_apply_f(a, [1.0_c_double, 2.0_c_double, 3.0_c_double], value=value, rc=rc)
    call check(rc == IFPM_ESTATE, "ifpm_apply_f before init is IFPM_ESTATE")
    call ifpm_diagnostics_f(a, cond=cond, rc=rc)
    call check(rc == IFPM_ESTATE, "ifpm_diagnostics_f before init is IFPM_ESTATE")
    call ifpm_approx_free(a)
    call case_done("estate")
  end subroutine test_estate_apply_before_init

  ! ifpm_approx_clear forgets the plan (apply is IFPM_ESTATE again), and the next init gives the
  ! same values as the first.
  subroutine test_clear_forgets_the_plan()
    type(c_ptr) :: p, a
    real(c_double), target :: first(4), again(4)
    real(c_double), parameter :: f(4) = [1.0_c_double, 3.0_c_double, 4.0_c_double, 8.0_c_double]
    integer(c_int) :: rc

    p = ifpm_particles_from_f([0.0_c_double, 1.0_c_double, 1.5_c_double, 3.5_c_double])
    a = ifpm_approx_alloc(ifpm_approx_ifpm, 1_c_size_t, c_null_ptr)
    call check(ifpm_approx_init(a, p) == IFPM_SUCCESS, "init: " // ifpm_last_error_f())
    call ifpm_apply_f(a, f, value=first, rc=rc)
    call check(rc == IFPM_SUCCESS, "apply")
    call ifpm_approx_clear(a)
    call ifpm_apply_f(a, f, value=again, rc=rc)
    call check(rc == IFPM_ESTATE, "apply after ifpm_approx_clear is IFPM_ESTATE")
    call check(ifpm_approx_init(a, p) == IFPM_SUCCESS, "init again: " // ifpm_last_error_f())
    call ifpm_apply_f(a, f, value=again, rc=rc)
    ! The same bits: compared as 64-bit integers (an equality test of reals draws a warning).
    call check(rc == IFPM_SUCCESS .and. all(transfer(again, 0_c_int64_t, 4) == transfer(first, 0_c_int64_t, 4)), &
      "the same values after clear and init")
    call ifpm_approx_free(a)
    call ifpm_particles_free(p)
    call case_done("clear")
  end subroutine test_clear_forgets_the_plan

  ! Two particles 10 apart with h = 1: neither sees the other, FPM's moment matrix is singular.
  ! The support repair (tested here without it: this is the fallback's case) would widen the
  ! supports up to 11.9 and join them.
  subroutine test_esing_strict()
    type(c_ptr) :: p, k, a
    integer(c_int) :: flags(2), rc
    real(c_double) :: value(2), grad(1, 2)

    p = ifpm_particles_from_f([0.0_c_double, 10.0_c_double])
    k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 1_c_size_t, 1.0_c_double)
    a = ifpm_approx_alloc(ifpm_approx_fpm, 1_c_size_t, k)
    call check(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_REPAIR, 0.0_c_double) == IFPM_SUCCESS, &
      "no support repair")
    call check(ifpm_approx_set_param(a, IFPM_PARAM_STRICT, 1.0_c_double) == IFPM_SUCCESS, &
      "strict")
    call check(ifpm_approx_init(a, p) == IFPM_ESING, "strict init is IFPM_ESING")
    call check(len(ifpm_last_error_f()) > 0, "with a message")
    ! Without strict mode the plan falls back, and says so.
    call check(ifpm_approx_set_param(a, IFPM_PARAM_STRICT, 0.0_c_double) == IFPM_SUCCESS, &
      "not strict")
    call check(ifpm_approx_init(a, p) == IFPM_SUCCESS, "init falls back")
    call ifpm_diagnostics_f(a, flags=flags, rc=rc)
    call check(rc == IFPM_SUCCESS .and. all(iand(flags, IFPM_FLAG_ISOLATED) /= 0), &
      "both particles flagged IFPM_FLAG_ISOLATED")
    call check(ifpm_approx_count_flagged(a) == 2, "count_flagged")
    ! With the repair, strict mode accepts both: widened to full order, the line through them.
    call check(ifpm_approx_set_param(a, IFPM_PARAM_STRICT, 1.0_c_double) == IFPM_SUCCESS, "strict")
    call check(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_REPAIR, 1.0_c_double) == IFPM_SUCCESS, &
      "support repair")
    call check(ifpm_approx_init(a, p) == IFPM_SUCCESS, "strict init with the repair: " // ifpm_last_error_f())
    call ifpm_diagnostics_f(a, flags=flags, rc=rc)
    call check(rc == IFPM_SUCCESS .and. all(flags == IFPM_FLAG_SUPPORT_WIDENED), "both SUPPORT_WIDENED")
    call ifpm_apply_f(a, [2.0_c_double, 5.0_c_double], value, grad, rc)
    call check(rc == IFPM_SUCCESS, "apply: " // ifpm_last_error_f())
    call check_near(value, [2.0_c_double, 5.0_c_double], rounding_1d, "values kept")
    call check_near(grad(1, :), [0.3_c_double, 0.3_c_double], rounding_1d, "the slope (5 - 2)/10")
    call ifpm_approx_free(a)
    call ifpm_kernel_free(k)
    call ifpm_particles_free(p)
    call case_done("esing")
  end subroutine test_esing_strict

  subroutine test_enomem()
    handler_code = -1
    call check(.not. c_associated(ifpm_particles_alloc(3_c_size_t, huge(0_c_size_t))), &
      "a set too large gives c_null_ptr")
    call check(handler_code == IFPM_ENOMEM, "the handler saw IFPM_ENOMEM")
    call case_done("enomem")
  end subroutine test_enomem

  ! Sizes the library cannot see are checked by the wrappers; their message is the last error
  ! until the library raises a newer one.
  subroutine test_wrapper_size_errors()
    type(c_ptr) :: p, a
    real(c_double) :: short(9), value(10), grad(4, 10), cond(10)
    integer(c_int) :: rc, flags(11)
    integer :: i

    p = paper_particles()
    a = planned("ifpm", 1, 1.0_c_double, p)
    value = -7
    call ifpm_apply_f(a, paper_x, value=short, rc=rc)
    call check(rc == IFPM_EBADLEN, "size(value) = 9 is IFPM_EBADLEN")
    call check_text(ifpm_last_error_f(), "ifpm_apply_f: size(value) is 9, must be 10", &
      "ifpm_last_error_f names the argument")
    call ifpm_apply_f(a, short, value=value, rc=rc)
    call check(rc == IFPM_EBADLEN, "size(f) = 9 is IFPM_EBADLEN")
    call check_near(value, [(-7.0_c_double, i = 1, 10)], 0.0_c_double, &
      "nothing written on failure")
    call ifpm_apply_f(a, paper_x, grad=grad, rc=rc)
    call check(rc == IFPM_EBADLEN, "size(grad, 1) = 4 is IFPM_EBADLEN")
    call check_text(ifpm_last_error_f(), "size(grad, 1) is 4", "names grad")
    handler_calls = 0
    handler_code = -1
    call ifpm_diagnostics_f(a, cond, flags, rc)
    call check(rc == IFPM_EBADLEN, "size(flags) = 11 is IFPM_EBADLEN")
    call check_text(ifpm_last_error_f(), "size(flags) is 11", "names flags")
    ! The wrappers' errors are the library's last error (per thread), its handler sees them.
    call check_text(ifpm_c_string(ifpm_last_error()), "ifpm_diagnostics_f: size(flags) is 11", &
      "ifpm_last_error() tells the wrapper's error")
    call check(ifpm_last_errno() == IFPM_EBADLEN, "ifpm_last_errno() is IFPM_EBADLEN")
    call check(handler_calls == 1 .and. handler_code == IFPM_EBADLEN, "the handler saw IFPM_EBADLEN once")
    call check_text(handler_reason, "size(flags) is 11", "the handler saw the wrapper's message")
    ! A success leaves the last error as it was; a newer library error replaces it.
    call ifpm_apply_f(a, paper_x, value=value, rc=rc)
    call check(rc == IFPM_SUCCESS, "valid sizes")
    call check_text(ifpm_last_error_f(), "size(flags) is 11", "still the last error")
    call check(ifpm_approx_set_param(a, IFPM_PARAM_ORDER, 3.0_c_double) == IFPM_EINVAL, "ORDER 3")
    call check_text(ifpm_last_error_f(), "ORDER", "the library's newer message")
    call ifpm_init_targets_f(a, p, rc)
    call check(rc == IFPM_EINVAL, "neither targets nor owned is IFPM_EINVAL")
    call check(ifpm_last_errno() == IFPM_EINVAL, "ifpm_last_errno() is IFPM_EINVAL")
    call check_text(ifpm_last_error_f(), "give targets or owned", "says what to give")
    call check(ifpm_approx_size(a) == 10, "the plan is kept")
    call ifpm_approx_free(a)
    call ifpm_particles_free(p)
    call case_done("wrapper_size_errors")
  end subroutine test_wrapper_size_errors

  ! ifpm_error(): an error found over the library recorded as the library's last error.
  subroutine test_error_recorded_by_caller()
    handler_calls = 0
    handler_code = -1
    call check(ifpm_error("my_solver: dt is 0" // c_null_char, "app.f90" // c_null_char, 12_c_int, &
      IFPM_EDOM) == IFPM_EDOM, "returns the code")
    call check(ifpm_last_error_f() == "my_solver: dt is 0", "the message: '" // ifpm_last_error_f() // "'")
    call check(ifpm_last_errno() == IFPM_EDOM, "the code")
    call check(handler_calls == 1 .and. handler_code == IFPM_EDOM, "the handler saw it")
    call check(handler_reason == "my_solver: dt is 0", "the handler's reason: '" // handler_reason // "'")
    call check(ifpm_error("not an error" // c_null_char, "app.f90" // c_null_char, 13_c_int, &
      IFPM_SUCCESS) == IFPM_SUCCESS, "IFPM_SUCCESS returns IFPM_SUCCESS")
    call check(ifpm_last_error_f() == "my_solver: dt is 0", "IFPM_SUCCESS records no message")
    call check(ifpm_last_errno() == IFPM_EDOM .and. handler_calls == 1, "IFPM_SUCCESS records no code")
    call case_done("error_recorded_by_caller")
  end subroutine test_error_recorded_by_caller

  subroutine test_strerror()
    integer(c_int) :: code

    do code = IFPM_EINVAL, IFPM_ESTATE
      call check(ifpm_strerror_f(code) /= "unknown error", "every code has its own message")
    end do
    call check(ifpm_strerror_f(IFPM_SUCCESS) == "success", "IFPM_SUCCESS")
    call check(ifpm_strerror_f(99_c_int) == "unknown error", "unknown code")
    call case_done("strerror")
  end subroutine test_strerror


  ! du/dt = -2 u from u = 1 on 11 particles of [0, 1], no derivative taken, explicit Euler with
  ! dt = 0.01 to t = 0.1: u = (1 - 2 dt)^steps at every particle.
  function reaction_scene_text() result(text)
    character(len=:), allocatable :: text

    text = "[scene]" // nl // "dim = 1" // nl // "method = fpm" // nl // &
      "[particles]" // nl // "layout = grid" // nl // "n = 11" // nl // "lo = 0" // nl // &
      "hi = 1" // nl // &
      "[field]" // nl // "initial = 1" // nl // &
      "[effects]" // nl // "reaction = 2" // nl // &
      "[time]" // nl // "t_end = 0.1" // nl // "dt = 0.01" // nl // "integrator = euler" // nl
  end function reaction_scene_text

  ! heat2d.ini on a 17 x 17 grid to t = 0.02: the slowest mode decaying,
  ! u = exp(-2 pi^2 t) sin(pi x) sin(pi y), with dt = auto and RK4.
  function heat_scene_text() result(text)
    character(len=:), allocatable :: text

    text = "[scene]" // nl // "dim = 2" // nl // "method = fpm" // nl // &
      "[particles]" // nl // "layout = grid" // nl // "n = 17 17" // nl // "lo = 0 0" // nl // &
      "hi = 1 1" // nl // &
      "[field]" // nl // "initial = sin(pi*x) * sin(pi*y)" // nl // &
      "[effects]" // nl // "diffusion = 1" // nl // &
      "[boundary]" // nl // "dirichlet = 0" // nl // &
      "[time]" // nl // "t_end = 0.02" // nl // &
      "[output]" // nl // "exact = exp(-2*pi^2*t) * sin(pi*x) * sin(pi*y)" // nl
  end function heat_scene_text

  ! The Taylor-Green vortex of examples/scenes/taylor_green.ini on a periodic 12 x 12 grid,
  ! weakly compressible (rho0 = 1, c0 = 10, the linear equation of state p = c0^2 (rho - rho0)).
  function flow_scene_text() result(text)
    character(len=:), allocatable :: text

    text = "[scene]" // nl // "dim = 2" // nl // "method = fpm" // nl // &
      "[particles]" // nl // "layout = grid" // nl // "n = 12 12" // nl // "lo = 0 0" // nl // &
      "hi = 1 1" // nl // "periodic = x y" // nl // &
      "[flow]" // nl // "density = 1" // nl // "sound_speed = 10" // nl // &
      "u = -cos(2*pi*x)*sin(2*pi*y)" // nl // "v = sin(2*pi*x)*cos(2*pi*y)" // nl // &
      "p = -(cos(4*pi*x) + cos(4*pi*y))/4" // nl // &
      "[effects]" // nl // "pressure = linear" // nl // "viscosity = 0.01" // nl // &
      "shifting = 4" // nl // &
      "[time]" // nl // "t_end = 0.01" // nl
  end function flow_scene_text

  subroutine test_scene_reaction_1d()
    type(c_ptr) :: s
    real(c_double) :: u(11), x(1, 11)
    integer(c_int) :: rc
    integer :: i

    s = ifpm_scene_load_string_f(reaction_scene_text(), "reaction.ini")
    call check(c_associated(s), "ifpm_scene_load_string_f: " // ifpm_last_error_f())
    call check(ifpm_scene_get_f(s, "scene.method") == "fpm", "scene.method")
    call check(ifpm_scene_get_f(s, "time.integrator") == "euler", "time.integrator")
    call check(ifpm_scene_get_f(s, "effects.diffusion") == "", "effects.diffusion not given")
    call check(ifpm_scene_laplacian_f(s) == "", "no diffusion, no Laplacian")
    call check(ifpm_scene_has_effect(s, IFPM_SCENE_REACTION) == 1, "has reaction")
    call check(ifpm_scene_has_effect(s, IFPM_SCENE_DIFFUSION) == 0, "has no diffusion")
    call check(ifpm_scene_dim(s) == 1, "ifpm_scene_dim")
    call check(ifpm_scene_started(s) == 0, "not started by loading")

    rc = ifpm_scene_run(s, c_null_funptr, c_null_ptr)
    call check(rc == IFPM_SUCCESS, "ifpm_scene_run: " // ifpm_last_error_f())
    call check(ifpm_scene_steps_taken(s) == 10, "10 steps taken")
    call check(ifpm_scene_total_steps(s) == 10, "10 steps to t_end")
    call check(ifpm_scene_size(s) == 11, "ifpm_scene_size")
    call check_near([ifpm_scene_time(s), ifpm_scene_dt(s)], [0.1_c_double, 0.01_c_double], &
      1e-17_c_double, "time and dt")
    call ifpm_scene_get_field_f(s, u, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_scene_get_field_f: " // ifpm_last_error_f())
    call check_near(u, [((1 - 0.02_c_double)**10, i = 1, 11)], 1e-14_c_double, &
      "u = (1 - 2 dt)^10")
    ! Both faces included, x_k = k/10.
    call ifpm_scene_get_positions_f(s, x, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_scene_get_positions_f: " // ifpm_last_error_f())
    call check_near(x(1, :), [(real(i, c_double) / 10, i = 0, 10)], 0.0_c_double, "x")
    call ifpm_scene_free(s)
    call case_done("scene_reaction_1d")
  end subroutine test_scene_reaction_1d

  subroutine test_scene_heat_2d()
    integer, parameter :: n = 17 * 17
    type(c_ptr) :: s
    real(c_double) :: u(n), exact(n), x(2, n), l2, linf, near_boundary
    logical :: on_face(n)
    integer(c_int) :: rc
    integer :: i, kx, ky
    type(ifpm_scene_counts), target :: counts

    s = ifpm_scene_load_string_f(heat_scene_text(), "heat.ini")
    call check(c_associated(s), "ifpm_scene_load_string_f: " // ifpm_last_error_f())
    call check(ifpm_scene_laplacian_f(s) == "positive", &
      "FPM's default Laplacian: '" // ifpm_scene_laplacian_f(s) // "'")
    call check(ifpm_scene_has_exact(s) == 1, "ifpm_scene_has_exact")
    rc = ifpm_scene_run(s, c_null_funptr, c_null_ptr)
    call check(rc == IFPM_SUCCESS, "ifpm_scene_run: " // ifpm_last_error_f())
    call check(ifpm_scene_size(s) == n, "17 x 17 particles")
    call check_near([ifpm_scene_time(s)], [0.02_c_double], 0.0_c_double, "t_end reached")

    ! Measured (release build, gcc 12, x86-64; 100 steps of dt = t_end/100): l2 2.108e-3,
    ! linf 4.487e-3, next to the boundary 8.614e-4. Asserted at about twice that.
    call ifpm_scene_errors_f(s, l2, linf, near_boundary, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_scene_errors_f: " // ifpm_last_error_f())
    call check(l2 < 4.2e-3_c_double, "l2 error")
    call check(linf < 9.0e-3_c_double, "linf error")
    call check(near_boundary < 1.7e-3_c_double, "linf error next to the boundary")
    call check(ifpm_scene_total_steps(s) == 100, "dt = auto: t_end/100")
    call check(ifpm_scene_laplacian_inconsistent(s) == 0, "every stencil exact for quadratics")
    ! Diffusion by the positive stencil with a Dirichlet band, RK4: no approximator, one stencil
    ! applied per stage, the band imposed at the start and after every stage.
    rc = ifpm_scene_operation_counts(s, c_loc(counts))
    call check(rc == IFPM_SUCCESS, "ifpm_scene_operation_counts: " // ifpm_last_error_f())
    call check(all([counts%approximator_builds, counts%laplacian_stencil_builds, &
      counts%rhs_evaluations, counts%gradient_applications, counts%laplacian_applications, &
      counts%stencil_applications, counts%source_evaluations, counts%boundary_impositions] &
      == [0_c_size_t, 1_c_size_t, 400_c_size_t, 0_c_size_t, 400_c_size_t, 400_c_size_t, &
      0_c_size_t, 401_c_size_t]), "operation counts of 100 RK4 steps")
    call check(ifpm_scene_operation_counts(s, c_null_ptr) == IFPM_EINVAL, &
      "ifpm_scene_operation_counts: NULL counts")

    ! x runs fastest; both faces included, and with dx = 1/16 every coordinate is exact.
    call ifpm_scene_get_positions_f(s, x, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_scene_get_positions_f: " // ifpm_last_error_f())
    call check_near([minval(x(1, :)), maxval(x(1, :)), minval(x(2, :)), maxval(x(2, :))], &
      [0.0_c_double, 1.0_c_double, 0.0_c_double, 1.0_c_double], 0.0_c_double, "the box")
    call check_near(x(1, :), [((real(kx, c_double) / 16, kx = 0, 16), ky = 0, 16)], &
      0.0_c_double, "x(1, :)")
    call check_near(x(2, :), [((real(ky, c_double) / 16, kx = 0, 16), ky = 0, 16)], &
      0.0_c_double, "x(2, :)")

    ! The Dirichlet value holds on the faces; the errors are those of the field and exact read.
    call ifpm_scene_get_field_f(s, u, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_scene_get_field_f: " // ifpm_last_error_f())
    call ifpm_scene_get_exact_f(s, exact, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_scene_get_exact_f: " // ifpm_last_error_f())
    on_face = [((kx == 0 .or. kx == 16 .or. ky == 0 .or. ky == 16, kx = 0, 16), ky = 0, 16)]
    call check(count(on_face) == 4 * 16, "64 particles on the faces")
    call check_near(pack(u, on_face), [(0.0_c_double, i = 1, 4 * 16)], 0.0_c_double, &
      "u on the faces")
    call check_near(exact, exp(-2 * acos(-1.0_c_double)**2 * 0.02_c_double) &
      * sin(acos(-1.0_c_double) * x(1, :)) * sin(acos(-1.0_c_double) * x(2, :)), &
      1e-15_c_double, "exact")
    call check_near([linf, l2], [maxval(abs(u - exact)), sqrt(sum((u - exact)**2) / n)] &
      / maxval(abs(exact)), 1e-15_c_double, "linf and l2 of the field and exact read")
    call ifpm_scene_free(s)
    call case_done("scene_heat_2d")
  end subroutine test_scene_heat_2d

  ! A scene file written here: loaded, run, and its errors named by the file's path and line.
  subroutine test_scene_load_file()
    character(len=*), parameter :: path = "test_fortran_scene.ini"
    type(c_ptr) :: s
    real(c_double) :: u(11)
    integer(c_int) :: rc
    integer :: i
    character(len=:), allocatable :: text

    call write_text_file(path, reaction_scene_text())
    s = ifpm_scene_load_file_f(path)
    call check(c_associated(s), "ifpm_scene_load_file_f: " // ifpm_last_error_f())
    call check(ifpm_scene_run(s, c_null_funptr, c_null_ptr) == IFPM_SUCCESS, &
      "ifpm_scene_run: " // ifpm_last_error_f())
    call ifpm_scene_get_field_f(s, u, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_scene_get_field_f: " // ifpm_last_error_f())
    call check_near(u, [((1 - 0.02_c_double)**10, i = 1, 11)], 1e-14_c_double, "u")
    call ifpm_scene_free(s)

    ! "dim = 1" -> "dim = 4" on line 2.
    text = reaction_scene_text()
    i = index(text, "dim = 1")
    call write_text_file(path, text(:i + 5) // "4" // text(i + 7:))
    handler_code = -1
    s = ifpm_scene_load_file_f(path)
    call check(.not. c_associated(s), "dim = 4 gives c_null_ptr")
    call check(handler_code == IFPM_EINVAL, "the handler saw IFPM_EINVAL")
    call check_text(ifpm_last_error_f(), path // ":2: [scene] dim", "file, line and key")
    call delete_file(path)

    s = ifpm_scene_load_file_f("no_such_directory/scene.ini")
    call check(.not. c_associated(s), "a missing file gives c_null_ptr")
    call check_text(ifpm_last_error_f(), "no_such_directory/scene.ini", "names the path")
    call case_done("scene_load_file")
  end subroutine test_scene_load_file

  subroutine write_text_file(path, text)
    character(len=*), intent(in) :: path, text
    integer :: unit, status

    open (newunit=unit, file=path, status="replace", action="write", iostat=status)
    call check(status == 0, "cannot write " // path)
    if (status /= 0) return
    write (unit, '(a)', advance="no") text  ! text ends with its newline
    close (unit)
  end subroutine write_text_file

  subroutine delete_file(path)
    character(len=*), intent(in) :: path
    integer :: unit, status

    open (newunit=unit, file=path, status="old", iostat=status)
    if (status == 0) close (unit, status="delete")
  end subroutine delete_file

  subroutine test_scene_errors()
    type(c_ptr) :: s
    real(c_double) :: u(11), short(10), x(2, 11), l2
    integer(c_int) :: rc
    integer :: i
    character(len=:), allocatable :: text, bad_text

    ! A refused value: nothing loaded, the message names the scene, the line and the key.
    text = reaction_scene_text()
    i = index(text, "method = fpm")
    bad_text = text(:i - 1) // "method = fem" // text(i + len("method = fpm"):)
    handler_code = -1
    s = ifpm_scene_load_string_f(bad_text, "bad_method.ini")
    call check(.not. c_associated(s), "method = fem gives c_null_ptr")
    call check(handler_code == IFPM_EINVAL, "the handler saw IFPM_EINVAL")
    call check_text(ifpm_last_error_f(), "bad_method.ini:3: [scene] method", "name, line, key")
    call check_text(ifpm_last_error_f(), "fem", "the message quotes the value")
    s = ifpm_scene_load_string_f(bad_text)
    call check(.not. c_associated(s), "without a name")
    call check_text(ifpm_last_error_f(), "<string>:3: [scene] method", "the default name")

    s = ifpm_scene_load_string_f(text, "reaction.ini")
    call check(c_associated(s), "ifpm_scene_load_string_f: " // ifpm_last_error_f())
    ! Overrides the scene refuses leave it as it was.
    call check(ifpm_scene_set_f(s, "effects.difusion", "1") == IFPM_EINVAL, &
      "an unknown key is IFPM_EINVAL")
    call check_text(ifpm_last_error_f(), "effects.difusion", "the message names the key")
    call check(ifpm_scene_set_f(s, "effects.reaction", "fast") == IFPM_EINVAL, &
      "a value that is not a number is IFPM_EINVAL")
    call check_text(ifpm_last_error_f(), "[effects] reaction", "the message names the key")
    call check(ifpm_scene_set_f(s, "effects.reaction", "") == IFPM_EINVAL, &
      "removing the only effect is IFPM_EINVAL")
    call check(ifpm_scene_get_f(s, "effects.reaction") == "2", "reaction still 2")
    call check(ifpm_scene_set_f(s, "effects.reaction", "4") == IFPM_SUCCESS, "reaction = 4")
    call check(ifpm_scene_get_f(s, "effects.reaction") == "4", "reaction now 4")
    call check(ifpm_scene_get_f(s, "no.such_key") == "", "an unknown key reads as ''")

    ! Before the start there is nothing to copy; u keeps its values.
    u = -7
    call ifpm_scene_get_field_f(s, u, rc)
    call check(rc == IFPM_ESTATE, "ifpm_scene_get_field_f before start is IFPM_ESTATE")
    call check_text(ifpm_last_error_f(), "not started", "the message says why")
    call check_near(u, [(-7.0_c_double, i = 1, 11)], 0.0_c_double, "u not written")
    call ifpm_scene_get_positions_f(s, x(1:1, :), rc)
    call check(rc == IFPM_ESTATE, "ifpm_scene_get_positions_f before start is IFPM_ESTATE")
    call ifpm_scene_get_exact_f(s, u, rc)
    call check(rc == IFPM_EINVAL, "ifpm_scene_get_exact_f without output.exact is IFPM_EINVAL")
    call ifpm_scene_errors_f(s, l2, rc=rc)
    call check(rc == IFPM_EINVAL, "ifpm_scene_errors_f without output.exact is IFPM_EINVAL")
    call check_text(ifpm_last_error_f(), "exact", "the message names output.exact")

    ! Started: the sizes are checked against the scene's; nothing is written on failure.
    call check(ifpm_scene_start(s) == IFPM_SUCCESS, "ifpm_scene_start: " // ifpm_last_error_f())
    short = -7
    call ifpm_scene_get_field_f(s, short, rc)
    call check(rc == IFPM_EBADLEN, "size(u) = 10 is IFPM_EBADLEN")
    call check_text(ifpm_last_error_f(), "ifpm_scene_get_field_f: size(u) is 10, must be 11", &
      "ifpm_last_error_f names the argument")
    call check_near(short, [(-7.0_c_double, i = 1, 10)], 0.0_c_double, "u not written")
    x = -7
    call ifpm_scene_get_positions_f(s, x, rc)
    call check(rc == IFPM_EBADLEN, "size(x, 1) = 2 in 1D is IFPM_EBADLEN")
    call check_text(ifpm_last_error_f(), "size(x, 1) is 2, must be the dimension 1", "names x")
    call check_near(reshape(x, [22]), [(-7.0_c_double, i = 1, 22)], 0.0_c_double, &
      "x not written")
    call ifpm_scene_get_positions_f(s, x(1:1, 1:10), rc)
    call check(rc == IFPM_EBADLEN, "size(x, 2) = 10 is IFPM_EBADLEN")
    call check_text(ifpm_last_error_f(), "size(x, 2) is 10, must be 11", "names x")
    call ifpm_scene_get_field_f(s, u, rc)
    call check(rc == IFPM_SUCCESS, "the right size")
    call check_near(u, [(1.0_c_double, i = 1, 11)], 0.0_c_double, "u = 1 at t = 0")
    call check(ifpm_scene_set_f(s, "effects.reaction", "1") == IFPM_ESTATE, &
      "ifpm_scene_set_f after start is IFPM_ESTATE")
    call check_text(ifpm_last_error_f(), "started", "the library's newer message")
    call ifpm_scene_free(s)

    ! c_null_ptr as the scene: IFPM_EINVAL, and "" from the string getters.
    call ifpm_scene_get_field_f(c_null_ptr, u, rc)
    call check(rc == IFPM_EINVAL, "ifpm_scene_get_field_f(c_null_ptr) is IFPM_EINVAL")
    call check(ifpm_scene_set_f(c_null_ptr, "effects.reaction", "1") == IFPM_EINVAL, &
      "ifpm_scene_set_f(c_null_ptr) is IFPM_EINVAL")
    call check(ifpm_scene_get_f(c_null_ptr, "scene.dim") == "", "ifpm_scene_get_f(c_null_ptr)")
    call check(ifpm_scene_laplacian_f(c_null_ptr) == "", "ifpm_scene_laplacian_f(c_null_ptr)")
    call check(ifpm_scene_stop(c_null_ptr) == IFPM_EINVAL, "ifpm_scene_stop(c_null_ptr)")
    call ifpm_scene_free(c_null_ptr)
    call case_done("scene_errors")
  end subroutine test_scene_errors

  ! A progress callback given the scene as user stops the run after step 3; the next run goes
  ! on from there to t_end.
  subroutine test_scene_stop()
    type(c_ptr) :: s
    real(c_double) :: u(11)
    integer(c_int) :: rc
    integer :: i

    s = ifpm_scene_load_string_f(reaction_scene_text(), "reaction.ini")
    call check(c_associated(s), "ifpm_scene_load_string_f: " // ifpm_last_error_f())
    stop_step = 3
    stop_status = -1
    progress_calls = 0
    rc = ifpm_scene_run(s, c_funloc(stop_scene_at_step), s)
    call check(rc == IFPM_SUCCESS, "a stopped run succeeds: " // ifpm_last_error_f())
    call check(stop_status == IFPM_SUCCESS, "ifpm_scene_stop from the callback")
    call check(ifpm_scene_steps_taken(s) == 3, "stopped after step 3")
    call check(progress_calls == 3 .and. progress_step == 3 .and. progress_total_steps == 10, &
      "called after steps 1, 2, 3 of 10")
    call check_near([progress_t, ifpm_scene_time(s)], [0.03_c_double, 0.03_c_double], &
      1e-17_c_double, "t after step 3")
    call ifpm_scene_get_field_f(s, u, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_scene_get_field_f: " // ifpm_last_error_f())
    call check_near(u, [((1 - 0.02_c_double)**3, i = 1, 11)], 1e-15_c_double, "u after 3 steps")

    ! A stop requested outside a run is forgotten when the next run begins.
    call check(ifpm_scene_stop(s) == IFPM_SUCCESS, "ifpm_scene_stop outside a run")
    rc = ifpm_scene_run(s, c_funloc(stop_scene_at_step), s)
    call check(rc == IFPM_SUCCESS, "the second run: " // ifpm_last_error_f())
    call check(ifpm_scene_steps_taken(s) == 10, "the second run reaches step 10")
    call check(progress_calls == 10 .and. progress_step == 10, "called after steps 4 to 10")
    call check_near([progress_t], [0.1_c_double], 0.0_c_double, "t_end at the last step")
    call ifpm_scene_get_field_f(s, u, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_scene_get_field_f: " // ifpm_last_error_f())
    call check_near(u, [((1 - 0.02_c_double)**10, i = 1, 11)], 1e-14_c_double, &
      "u after 10 steps")
    call ifpm_scene_free(s)
    call case_done("scene_stop")
  end subroutine test_scene_stop

  ! A flow: at t = 0 its velocity, density and pressure are the [flow] expressions at the
  ! particles (the density rho0 + p / c0^2 of the linear equation of state, from which the
  ! pressure is computed back: c0^2 = 100 times the density's rounding); one step evaluates the
  ! pressure term and not the absent body force. A field scene has none of them: IFPM_EINVAL,
  ! the arrays as they were.
  subroutine test_scene_flow()
    integer, parameter :: n = 12 * 12
    real(c_double), parameter :: two_pi = 2 * acos(-1.0_c_double)
    type(c_ptr) :: s
    real(c_double) :: x(2, n), v(2, n), p(n), rho(n), p0(n), field_v(1, 11), field_p(11)
    real(c_double) :: short(n - 1)
    integer(c_size_t) :: evaluations
    integer(c_int) :: rc
    integer :: i

    s = ifpm_scene_load_string_f(flow_scene_text(), "flow.ini")
    call check(c_associated(s), "ifpm_scene_load_string_f: " // ifpm_last_error_f())
    call check(ifpm_scene_has_effect(s, IFPM_SCENE_PRESSURE) == 1, "has pressure")
    call check(ifpm_scene_has_effect(s, IFPM_SCENE_SHIFTING) == 1, "has shifting")
    call check(ifpm_scene_has_effect(s, IFPM_SCENE_BODY_FORCE) == 0, "has no body force")
    call check(ifpm_c_string(ifpm_scene_effect_name(IFPM_SCENE_DENSITY_DIFFUSION)) == "density_diffusion", &
      "ifpm_scene_effect_name(IFPM_SCENE_DENSITY_DIFFUSION)")
    call check(.not. c_associated(ifpm_scene_effect_name(IFPM_SCENE_EFFECT_COUNT)), &
      "no effect IFPM_SCENE_EFFECT_COUNT")
    v = -7
    call ifpm_scene_get_velocity_f(s, v, rc)
    call check(rc == IFPM_ESTATE, "ifpm_scene_get_velocity_f before start is IFPM_ESTATE")
    call check_near(reshape(v, [2 * n]), [(-7.0_c_double, i = 1, 2 * n)], 0.0_c_double, "v not written")
    evaluations = 99
    call check(ifpm_scene_effect_evaluations(s, IFPM_SCENE_PRESSURE, evaluations) == IFPM_SUCCESS, &
      "ifpm_scene_effect_evaluations before start: " // ifpm_last_error_f())
    call check(evaluations == 0, "no evaluation before start")

    call check(ifpm_scene_start(s) == IFPM_SUCCESS, "ifpm_scene_start: " // ifpm_last_error_f())
    call check(ifpm_scene_size(s) == n, "12 x 12 particles")
    call ifpm_scene_get_positions_f(s, x, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_scene_get_positions_f: " // ifpm_last_error_f())
    call ifpm_scene_get_velocity_f(s, v, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_scene_get_velocity_f: " // ifpm_last_error_f())
    call check_near(v(1, :), -cos(two_pi * x(1, :)) * sin(two_pi * x(2, :)), 1e-14_c_double, "u at t = 0")
    call check_near(v(2, :), sin(two_pi * x(1, :)) * cos(two_pi * x(2, :)), 1e-14_c_double, "v at t = 0")
    p0 = -(cos(2 * two_pi * x(1, :)) + cos(2 * two_pi * x(2, :))) / 4
    call ifpm_scene_get_density_f(s, rho, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_scene_get_density_f: " // ifpm_last_error_f())
    call check_near(rho, 1 + p0 / 100, 1e-14_c_double, "rho = rho0 + p / c0^2 at t = 0")
    call ifpm_scene_get_pressure_f(s, p, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_scene_get_pressure_f: " // ifpm_last_error_f())
    call check_near(p, p0, 1e-12_c_double, "p at t = 0")
    p = -7
    call ifpm_scene_get_pressure_f(s, short, rc)
    call check(rc == IFPM_EBADLEN, "size(p) = n - 1 is IFPM_EBADLEN")
    call check_text(ifpm_last_error_f(), "ifpm_scene_get_pressure_f: size(p) is 143, must be 144", "names p")
    call ifpm_scene_get_velocity_f(s, v(1:1, :), rc)
    call check(rc == IFPM_EBADLEN, "size(v, 1) = 1 in 2D is IFPM_EBADLEN")
    call check_text(ifpm_last_error_f(), "size(v, 1) is 1, must be the dimension 2", "names v")

    call check(ifpm_scene_step(s) == IFPM_SUCCESS, "ifpm_scene_step: " // ifpm_last_error_f())
    call check(ifpm_scene_effect_evaluations(s, IFPM_SCENE_PRESSURE, evaluations) == IFPM_SUCCESS, &
      "ifpm_scene_effect_evaluations: " // ifpm_last_error_f())
    call check(evaluations > 0, "one step evaluates the pressure term")
    evaluations = 99
    call check(ifpm_scene_effect_evaluations(s, IFPM_SCENE_BODY_FORCE, evaluations) == IFPM_SUCCESS, &
      "ifpm_scene_effect_evaluations: " // ifpm_last_error_f())
    call check(evaluations == 0, "the absent body force is never evaluated")
    call check(ifpm_scene_effect_evaluations(s, IFPM_SCENE_EFFECT_COUNT, evaluations) == IFPM_EINVAL, &
      "an unknown effect is IFPM_EINVAL")
    call check(ifpm_scene_effect_evaluations(c_null_ptr, IFPM_SCENE_PRESSURE, evaluations) == IFPM_EINVAL, &
      "a NULL scene is IFPM_EINVAL")
    call ifpm_scene_free(s)

    s = ifpm_scene_load_string_f(reaction_scene_text(), "reaction.ini")
    call check(ifpm_scene_start(s) == IFPM_SUCCESS, "ifpm_scene_start: " // ifpm_last_error_f())
    field_v = -7
    field_p = -7
    call ifpm_scene_get_velocity_f(s, field_v, rc)
    call check(rc == IFPM_EINVAL, "ifpm_scene_get_velocity_f of a field scene is IFPM_EINVAL")
    call check_text(ifpm_last_error_f(), "not a flow", "the message says why")
    call ifpm_scene_get_pressure_f(s, field_p, rc)
    call check(rc == IFPM_EINVAL, "ifpm_scene_get_pressure_f of a field scene is IFPM_EINVAL")
    call ifpm_scene_get_density_f(s, field_p, rc)
    call check(rc == IFPM_EINVAL, "ifpm_scene_get_density_f of a field scene is IFPM_EINVAL")
    call check_near([reshape(field_v, [11]), field_p], [(-7.0_c_double, i = 1, 22)], 0.0_c_double, &
      "nothing written")
    call ifpm_scene_free(s)
    call case_done("scene_flow")
  end subroutine test_scene_flow

end program test_fortran
