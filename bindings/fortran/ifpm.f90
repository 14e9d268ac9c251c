!> Fortran interface to libifpm (ISO_C_BINDING), module ifpm.
!>
!> The first part mirrors the C headers include/ifpm/*.h one to one: every constant, every type
!> object and every function under its C name (tools/check_fortran_interface.py checks this
!> against the headers). The second part adds procedures ending in _f that take Fortran arrays
!> and strings.
!>
!> Conventions of the raw interfaces:
!> - handles and type objects are type(c_ptr); c_null_ptr is C's NULL;
!> - strings go in NUL-terminated ("fpm"//c_null_char); strings coming out are type(c_ptr),
!>   turned into Fortran strings by ifpm_c_string();
!> - input arrays are plain Fortran arrays; output arrays that C allows to be NULL are
!>   type(c_ptr): pass c_loc(array) (the array needs the target attribute) or c_null_ptr;
!> - positions and gradients are point-major, which is a Fortran array x(dim, n).
!>
!> .mod files are compiler-specific: compile this source with the compiler of the program that
!> uses it, and link with -lifpm.
module ifpm
  use, intrinsic :: iso_c_binding, only: c_ptr, c_funptr, c_int, c_size_t, c_double, c_char, &
    c_null_ptr, c_null_char, c_loc, c_f_pointer, c_associated
  implicit none

  ! Status codes (ifpm_errno.h).
  integer(c_int), parameter :: IFPM_SUCCESS = 0
  integer(c_int), parameter :: IFPM_EINVAL = 1
  integer(c_int), parameter :: IFPM_EDOM = 2
  integer(c_int), parameter :: IFPM_EBADLEN = 3
  integer(c_int), parameter :: IFPM_ENOMEM = 4
  integer(c_int), parameter :: IFPM_ESING = 5
  integer(c_int), parameter :: IFPM_ESTATE = 6

  ! Keys of ifpm_approx_set_param() and ifpm_approx_get_param() (ifpm_param, ifpm_approx.h).
  integer(c_int), parameter :: IFPM_PARAM_ORDER = 1
  integer(c_int), parameter :: IFPM_PARAM_COND_MAX = 2
  integer(c_int), parameter :: IFPM_PARAM_THREADS = 3
  integer(c_int), parameter :: IFPM_PARAM_STRICT = 4
  integer(c_int), parameter :: IFPM_PARAM_STENCIL_COND = 5
  integer(c_int), parameter :: IFPM_PARAM_LAPLACIAN = 6
  !> sph, fpm: k >= 1 gives each particle the support SUPPORT_FACTOR times the distance to its
  !> k-th nearest other particle; 0 (the default): the particles' smoothing lengths, else the kernel's h.
  integer(c_int), parameter :: IFPM_PARAM_SUPPORT_NEIGHBOURS = 7
  !> The factor of SUPPORT_NEIGHBOURS: finite and > 1, default 1.5.
  integer(c_int), parameter :: IFPM_PARAM_SUPPORT_FACTOR = 8
  !> fpm: 1 (the default) widens a support too sparse by 1.25, 1.25^2, ... before any fallback; 0: no retry.
  integer(c_int), parameter :: IFPM_PARAM_SUPPORT_REPAIR = 9
  !> ifpm, 2D/3D: 1 (the default) takes a stencil that extrapolates less than the nearest set; 0: the paper's.
  integer(c_int), parameter :: IFPM_PARAM_STENCIL_SEARCH = 10
  !> Not a parameter: makes every C int a valid ifpm_param value.
  integer(c_int), parameter :: IFPM_PARAM_MAX_ENUM = 2147483647

  ! Values of IFPM_PARAM_LAPLACIAN (ifpm_laplacian, ifpm_approx.h).
  integer(c_int), parameter :: IFPM_LAPLACIAN_AUTO = 0
  integer(c_int), parameter :: IFPM_LAPLACIAN_HESSIAN_TRACE = 1
  integer(c_int), parameter :: IFPM_LAPLACIAN_POSITIVE = 2
  integer(c_int), parameter :: IFPM_LAPLACIAN_BROOKSHAW = 3

  ! Per-particle diagnostic bits of ifpm_approx_diagnostics() (ifpm_approx.h); test them with
  ! iand(flags(i), IFPM_FLAG_ISOLATED) /= 0.
  integer(c_int), parameter :: IFPM_FLAG_OK = 0
  integer(c_int), parameter :: IFPM_FLAG_ILL_CONDITIONED = 1
  integer(c_int), parameter :: IFPM_FLAG_STENCIL_REPAIRED = 2
  integer(c_int), parameter :: IFPM_FLAG_REDUCED_ORDER = 4
  integer(c_int), parameter :: IFPM_FLAG_ISOLATED = 8
  integer(c_int), parameter :: IFPM_FLAG_EXTRAPOLATED = 16
  !> ifpm_approx_laplacian_diagnostics() only: a row without a positive stencil exact for quadratics.
  integer(c_int), parameter :: IFPM_FLAG_LAPLACIAN_INCONSISTENT = 32
  !> fpm: the support was widened (IFPM_PARAM_SUPPORT_REPAIR); alone, the answer is of full order.
  integer(c_int), parameter :: IFPM_FLAG_SUPPORT_WIDENED = 64

  ! Scene effects (ifpm_scene_effect) and particle regions (ifpm_scene.h).
  integer(c_int), parameter :: IFPM_SCENE_DIFFUSION = 0
  integer(c_int), parameter :: IFPM_SCENE_ADVECTION = 1
  integer(c_int), parameter :: IFPM_SCENE_REACTION = 2
  integer(c_int), parameter :: IFPM_SCENE_SOURCE = 3
  integer(c_int), parameter :: IFPM_SCENE_BOUNDARY = 4
  !> The terms of a flow (a scene with a [flow] section).
  integer(c_int), parameter :: IFPM_SCENE_PRESSURE = 5
  integer(c_int), parameter :: IFPM_SCENE_VISCOSITY = 6
  integer(c_int), parameter :: IFPM_SCENE_BODY_FORCE = 7
  integer(c_int), parameter :: IFPM_SCENE_DENSITY_DIFFUSION = 8
  integer(c_int), parameter :: IFPM_SCENE_SHIFTING = 9
  integer(c_int), parameter :: IFPM_SCENE_EFFECT_COUNT = 10
  integer(c_int), parameter :: IFPM_SCENE_REGION_INTERIOR = 0
  integer(c_int), parameter :: IFPM_SCENE_REGION_BOUNDARY = 1
  integer(c_int), parameter :: IFPM_SCENE_REGION_NEXT_TO_BOUNDARY = 2

  !> ifpm_scene_counts (ifpm_scene.h): the work a scene has done, counted exactly, field for
  !> field in the C order. Read with rc = ifpm_scene_operation_counts(s, c_loc(counts)) into a
  !> type(ifpm_scene_counts), target :: counts.
  type, bind(C) :: ifpm_scene_counts
    integer(c_size_t) :: approximator_builds
    integer(c_size_t) :: laplacian_stencil_builds
    integer(c_size_t) :: rhs_evaluations
    integer(c_size_t) :: gradient_applications
    integer(c_size_t) :: laplacian_applications
    integer(c_size_t) :: stencil_applications
    integer(c_size_t) :: source_evaluations
    integer(c_size_t) :: boundary_impositions
  end type ifpm_scene_counts

  ! Kernel and method type objects. In C each is a `const T *` variable, which is what a bind(C)
  ! type(c_ptr) variable is; protected because the library owns their values.
  type(c_ptr), protected, bind(C, name="ifpm_kernel_cubic_spline") :: ifpm_kernel_cubic_spline
  type(c_ptr), protected, bind(C, name="ifpm_kernel_quintic_spline") :: ifpm_kernel_quintic_spline
  type(c_ptr), protected, bind(C, name="ifpm_kernel_wendland_c2") :: ifpm_kernel_wendland_c2
  type(c_ptr), protected, bind(C, name="ifpm_kernel_gaussian") :: ifpm_kernel_gaussian
  type(c_ptr), protected, bind(C, name="ifpm_approx_sph") :: ifpm_approx_sph
  type(c_ptr), protected, bind(C, name="ifpm_approx_fpm") :: ifpm_approx_fpm
  type(c_ptr), protected, bind(C, name="ifpm_approx_ifpm") :: ifpm_approx_ifpm

  !> Signature of an error handler; install one with
  !> previous = ifpm_set_error_handler(c_funloc(my_handler)).
  !> reason and file are NUL-terminated C strings (read them with ifpm_c_string()).
  abstract interface
    subroutine ifpm_error_handler_t(reason, file, line, ifpm_errno) bind(C)
      import :: c_ptr, c_int
      type(c_ptr), value :: reason
      type(c_ptr), value :: file
      integer(c_int), value :: line
      integer(c_int), value :: ifpm_errno
    end subroutine ifpm_error_handler_t

    !> Progress callback of ifpm_scene_run(): pass c_funloc(my_progress) or c_null_funptr.
    subroutine ifpm_scene_progress_t(step, total_steps, t, user) bind(C)
      import :: c_size_t, c_double, c_ptr
      integer(c_size_t), value :: step
      integer(c_size_t), value :: total_steps
      real(c_double), value :: t
      type(c_ptr), value :: user
    end subroutine ifpm_scene_progress_t
  end interface

  interface
    ! ---- ifpm_errno.h
    function ifpm_strerror(ifpm_errno) bind(C, name="ifpm_strerror") result(message)
      import :: c_ptr, c_int
      integer(c_int), value :: ifpm_errno
      type(c_ptr) :: message
    end function ifpm_strerror

    function ifpm_last_error() bind(C, name="ifpm_last_error") result(message)
      import :: c_ptr
      type(c_ptr) :: message
    end function ifpm_last_error

    !> Code of the last error raised in this thread (IFPM_SUCCESS if none yet).
    function ifpm_last_errno() bind(C, name="ifpm_last_errno") result(code)
      import :: c_int
      integer(c_int) :: code
    end function ifpm_last_errno

    function ifpm_set_error_handler(handler) bind(C, name="ifpm_set_error_handler") &
        result(previous)
      import :: c_funptr
      type(c_funptr), value :: handler
      type(c_funptr) :: previous
    end function ifpm_set_error_handler

    !> Records reason (NUL-terminated) as the calling thread's last error, code ifpm_errno, and
    !> calls the error handler; returns ifpm_errno. For code over the library, as the _f
    !> wrappers' size errors: ifpm_last_error() and ifpm_last_errno() then tell them too.
    function ifpm_error(reason, file, line, ifpm_errno) bind(C, name="ifpm_error") result(status)
      import :: c_char, c_int
      character(kind=c_char), intent(in) :: reason(*)
      character(kind=c_char), intent(in) :: file(*)
      integer(c_int), value :: line
      integer(c_int), value :: ifpm_errno
      integer(c_int) :: status
    end function ifpm_error

    ! ---- ifpm_version.h
    function ifpm_version() bind(C, name="ifpm_version") result(version)
      import :: c_ptr
      type(c_ptr) :: version
    end function ifpm_version

    ! ---- ifpm_particles.h
    function ifpm_particles_alloc(dim, n) bind(C, name="ifpm_particles_alloc") result(p)
      import :: c_ptr, c_size_t
      integer(c_size_t), value :: dim
      integer(c_size_t), value :: n
      type(c_ptr) :: p
    end function ifpm_particles_alloc

    subroutine ifpm_particles_free(p) bind(C, name="ifpm_particles_free")
      import :: c_ptr
      type(c_ptr), value :: p
    end subroutine ifpm_particles_free

    function ifpm_particles_dim(p) bind(C, name="ifpm_particles_dim") result(dim)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: p
      integer(c_size_t) :: dim
    end function ifpm_particles_dim

    function ifpm_particles_size(p) bind(C, name="ifpm_particles_size") result(n)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: p
      integer(c_size_t) :: n
    end function ifpm_particles_size

    function ifpm_particles_set_positions(p, x) bind(C, name="ifpm_particles_set_positions") &
        result(status)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: p
      real(c_double), intent(in) :: x(*)
      integer(c_int) :: status
    end function ifpm_particles_set_positions

    function ifpm_particles_set_volumes(p, v) bind(C, name="ifpm_particles_set_volumes") &
        result(status)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: p
      real(c_double), intent(in) :: v(*)
      integer(c_int) :: status
    end function ifpm_particles_set_volumes

    function ifpm_particles_volumes_uniform(p, v) bind(C, name="ifpm_particles_volumes_uniform") &
        result(status)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: p
      real(c_double), value :: v
      integer(c_int) :: status
    end function ifpm_particles_volumes_uniform

    function ifpm_particles_volumes_voronoi1d(p, lo, hi) &
        bind(C, name="ifpm_particles_volumes_voronoi1d") result(status)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: p
      real(c_double), value :: lo
      real(c_double), value :: hi
      integer(c_int) :: status
    end function ifpm_particles_volumes_voronoi1d

    !> h: c_loc of n doubles, one smoothing length per particle (sph and fpm then use them in
    !> place of the kernel's h), or c_null_ptr to remove them. IFPM_EDOM names the first bad one.
    function ifpm_particles_set_smoothing_lengths(p, h) &
        bind(C, name="ifpm_particles_set_smoothing_lengths") result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: p
      type(c_ptr), value :: h
      integer(c_int) :: status
    end function ifpm_particles_set_smoothing_lengths

    !> The set's n smoothing lengths (owned by the set), c_null_ptr until set:
    !> c_f_pointer(ptr, h, [n]).
    function ifpm_particles_smoothing_lengths(p) bind(C, name="ifpm_particles_smoothing_lengths") &
        result(h)
      import :: c_ptr
      type(c_ptr), value :: p
      type(c_ptr) :: h
    end function ifpm_particles_smoothing_lengths

    !> Volumes V_i = 1 / sum_j W(x_i - x_j; h_i) from the kernel k (of the set's dim).
    function ifpm_particles_volumes_from_density(p, k) &
        bind(C, name="ifpm_particles_volumes_from_density") result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: p
      type(c_ptr), value :: k
      integer(c_int) :: status
    end function ifpm_particles_volumes_from_density

    !> grad: a (dim, n) array, grad C of particle shifting (shift by -D grad); spacing > 0, the
    !> particles' mean spacing. Nothing is written on failure. Added in 0.3.
    function ifpm_particles_concentration_gradient(p, k, spacing, grad) &
        bind(C, name="ifpm_particles_concentration_gradient") result(status)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: p
      type(c_ptr), value :: k
      real(c_double), value :: spacing
      real(c_double), intent(out) :: grad(*)
      integer(c_int) :: status
    end function ifpm_particles_concentration_gradient

    !> The set's n*dim positions (owned by the set): c_f_pointer(ptr, x, [dim, n]).
    function ifpm_particles_positions(p) bind(C, name="ifpm_particles_positions") result(x)
      import :: c_ptr
      type(c_ptr), value :: p
      type(c_ptr) :: x
    end function ifpm_particles_positions

    !> The set's n volumes (owned by the set): c_f_pointer(ptr, v, [n]).
    function ifpm_particles_volumes(p) bind(C, name="ifpm_particles_volumes") result(v)
      import :: c_ptr
      type(c_ptr), value :: p
      type(c_ptr) :: v
    end function ifpm_particles_volumes

    !> Bit d of axes (0-based) makes axis d periodic with period hi(d) - lo(d) (lo, hi: c_loc of
    !> dim doubles, or c_null_ptr with axes = 0, which removes periodicity); positions are then
    !> taken modulo the period. IFPM_EINVAL names the axis. Added in 0.3.
    function ifpm_particles_set_periodic(p, axes, lo, hi) bind(C, name="ifpm_particles_set_periodic") &
        result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: p
      integer(c_int), value :: axes
      type(c_ptr), value :: lo
      type(c_ptr), value :: hi
      integer(c_int) :: status
    end function ifpm_particles_set_periodic

    !> The periodic axes (bit d: axis d), 0 if none; lo, hi: c_loc of dim doubles or c_null_ptr.
    function ifpm_particles_periodic(p, lo, hi) bind(C, name="ifpm_particles_periodic") result(axes)
      import :: c_ptr, c_int
      type(c_ptr), value :: p
      type(c_ptr), value :: lo
      type(c_ptr), value :: hi
      integer(c_int) :: axes
    end function ifpm_particles_periodic

    ! ---- ifpm_kernel.h
    !> c_null_ptr if name is unknown (IFPM_EINVAL in ifpm_last_error()).
    function ifpm_kernel_type_by_name(name) bind(C, name="ifpm_kernel_type_by_name") result(T)
      import :: c_ptr, c_char
      character(kind=c_char), intent(in) :: name(*)
      type(c_ptr) :: T
    end function ifpm_kernel_type_by_name

    function ifpm_kernel_alloc(T, dim, h) bind(C, name="ifpm_kernel_alloc") result(k)
      import :: c_ptr, c_size_t, c_double
      type(c_ptr), value :: T
      integer(c_size_t), value :: dim
      real(c_double), value :: h
      type(c_ptr) :: k
    end function ifpm_kernel_alloc

    subroutine ifpm_kernel_free(k) bind(C, name="ifpm_kernel_free")
      import :: c_ptr
      type(c_ptr), value :: k
    end subroutine ifpm_kernel_free

    function ifpm_kernel_name(k) bind(C, name="ifpm_kernel_name") result(name)
      import :: c_ptr
      type(c_ptr), value :: k
      type(c_ptr) :: name
    end function ifpm_kernel_name

    function ifpm_kernel_h(k) bind(C, name="ifpm_kernel_h") result(h)
      import :: c_ptr, c_double
      type(c_ptr), value :: k
      real(c_double) :: h
    end function ifpm_kernel_h

    function ifpm_kernel_dim(k) bind(C, name="ifpm_kernel_dim") result(dim)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: k
      integer(c_size_t) :: dim
    end function ifpm_kernel_dim

    function ifpm_kernel_support(k) bind(C, name="ifpm_kernel_support") result(radius)
      import :: c_ptr, c_double
      type(c_ptr), value :: k
      real(c_double) :: radius
    end function ifpm_kernel_support

    !> w = W(r); grad: c_loc of dim doubles for dW/dr, or c_null_ptr.
    function ifpm_kernel_eval(k, r, w, grad) bind(C, name="ifpm_kernel_eval") result(status)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: k
      real(c_double), intent(in) :: r(*)
      real(c_double), intent(out) :: w
      type(c_ptr), value :: grad
      integer(c_int) :: status
    end function ifpm_kernel_eval

    !> W, dW/dr and the Hessian at r; w, grad: c_loc or c_null_ptr; hess(dim*(dim+1)/2), upper
    !> triangle row by row (2D xx xy yy; 3D xx xy xz yy yz zz).
    function ifpm_kernel_eval_hessian(k, r, w, grad, hess) bind(C, name="ifpm_kernel_eval_hessian") &
        result(status)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: k
      real(c_double), intent(in) :: r(*)
      type(c_ptr), value :: w
      type(c_ptr), value :: grad
      real(c_double), intent(out) :: hess(*)
      integer(c_int) :: status
    end function ifpm_kernel_eval_hessian

    ! ---- ifpm_approx.h
    !> c_null_ptr if name is unknown (IFPM_EINVAL in ifpm_last_error()).
    function ifpm_approx_type_by_name(name) bind(C, name="ifpm_approx_type_by_name") result(T)
      import :: c_ptr, c_char
      character(kind=c_char), intent(in) :: name(*)
      type(c_ptr) :: T
    end function ifpm_approx_type_by_name

    !> k may be c_null_ptr for ifpm_approx_ifpm.
    function ifpm_approx_alloc(T, dim, k) bind(C, name="ifpm_approx_alloc") result(a)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: T
      integer(c_size_t), value :: dim
      type(c_ptr), value :: k
      type(c_ptr) :: a
    end function ifpm_approx_alloc

    subroutine ifpm_approx_free(a) bind(C, name="ifpm_approx_free")
      import :: c_ptr
      type(c_ptr), value :: a
    end subroutine ifpm_approx_free

    !> Forget the plan but keep its memory for the next init (see ifpm_approx.h).
    subroutine ifpm_approx_clear(a) bind(C, name="ifpm_approx_clear")
      import :: c_ptr
      type(c_ptr), value :: a
    end subroutine ifpm_approx_clear

    function ifpm_approx_name(a) bind(C, name="ifpm_approx_name") result(name)
      import :: c_ptr
      type(c_ptr), value :: a
      type(c_ptr) :: name
    end function ifpm_approx_name

    !> Dimension of the approximator (0 if a is NULL).
    function ifpm_approx_dim(a) bind(C, name="ifpm_approx_dim") result(dim)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: a
      integer(c_size_t) :: dim
    end function ifpm_approx_dim

    !> key: one of IFPM_PARAM_*.
    function ifpm_approx_set_param(a, key, value) bind(C, name="ifpm_approx_set_param") &
        result(status)
      import :: c_ptr, c_int, c_double
      type(c_ptr), value :: a
      integer(c_int), value :: key
      real(c_double), value :: value
      integer(c_int) :: status
    end function ifpm_approx_set_param

    function ifpm_approx_get_param(a, key, value) bind(C, name="ifpm_approx_get_param") &
        result(status)
      import :: c_ptr, c_int, c_double
      type(c_ptr), value :: a
      integer(c_int), value :: key
      real(c_double), intent(out) :: value
      integer(c_int) :: status
    end function ifpm_approx_get_param

    function ifpm_approx_init(a, p) bind(C, name="ifpm_approx_init") result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: a
      type(c_ptr), value :: p
      integer(c_int) :: status
    end function ifpm_approx_init

    !> value: c_loc of n doubles or c_null_ptr; grad: c_loc of a (dim, n) array or c_null_ptr.
    function ifpm_approx_apply(a, f, value, grad) bind(C, name="ifpm_approx_apply") &
        result(status)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: a
      real(c_double), intent(in) :: f(*)
      type(c_ptr), value :: value
      type(c_ptr), value :: grad
      integer(c_int) :: status
    end function ifpm_approx_apply

    !> targets: c_loc of m*dim doubles, a (dim, m) array, or c_null_ptr for the first m particles
    !> of sources (owned particles first).
    function ifpm_approx_init_targets(a, sources, targets, m) bind(C, name="ifpm_approx_init_targets") &
        result(status)
      import :: c_ptr, c_size_t, c_int
      type(c_ptr), value :: a
      type(c_ptr), value :: sources
      type(c_ptr), value :: targets
      integer(c_size_t), value :: m
      integer(c_int) :: status
    end function ifpm_approx_init_targets

    !> f: n*k values, f(k, n) in Fortran; value: c_loc of n*k doubles or c_null_ptr; grad: c_loc
    !> of n*k*dim doubles, grad(dim, k, n), or c_null_ptr.
    function ifpm_approx_apply_many(a, k, f, value, grad) bind(C, name="ifpm_approx_apply_many") &
        result(status)
      import :: c_ptr, c_size_t, c_double, c_int
      type(c_ptr), value :: a
      integer(c_size_t), value :: k
      real(c_double), intent(in) :: f(*)
      type(c_ptr), value :: value
      type(c_ptr), value :: grad
      integer(c_int) :: status
    end function ifpm_approx_apply_many

    !> hess: dim*(dim+1)/2 doubles per row, a (ncomp, n) array (upper triangle row by row);
    !> IFPM_EINVAL unless the plan is of order 2.
    function ifpm_approx_apply_hessian(a, f, hess) bind(C, name="ifpm_approx_apply_hessian") &
        result(status)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: a
      real(c_double), intent(in) :: f(*)
      real(c_double), intent(out) :: hess(*)
      integer(c_int) :: status
    end function ifpm_approx_apply_hessian

    !> f: n values at the sources; lap: one value per row.
    function ifpm_approx_apply_laplacian(a, f, lap) bind(C, name="ifpm_approx_apply_laplacian") &
        result(status)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: a
      real(c_double), intent(in) :: f(*)
      real(c_double), intent(inout) :: lap(*)
      integer(c_int) :: status
    end function ifpm_approx_apply_laplacian

    !> diagonal: c_loc of one double per row or c_null_ptr; flags: c_loc of one integer(c_int)
    !> per row or c_null_ptr.
    function ifpm_approx_laplacian_diagnostics(a, diagonal, flags) &
        bind(C, name="ifpm_approx_laplacian_diagnostics") result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: a
      type(c_ptr), value :: diagonal
      type(c_ptr), value :: flags
      integer(c_int) :: status
    end function ifpm_approx_laplacian_diagnostics

    !> cond: c_loc of n doubles or c_null_ptr; flags: c_loc of n integer(c_int) or c_null_ptr.
    function ifpm_approx_diagnostics(a, cond, flags) bind(C, name="ifpm_approx_diagnostics") &
        result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: a
      type(c_ptr), value :: cond
      type(c_ptr), value :: flags
      integer(c_int) :: status
    end function ifpm_approx_diagnostics

    function ifpm_approx_count_flagged(a) bind(C, name="ifpm_approx_count_flagged") &
        result(count)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: a
      integer(c_size_t) :: count
    end function ifpm_approx_count_flagged

    function ifpm_approx_size(a) bind(C, name="ifpm_approx_size") result(n)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: a
      integer(c_size_t) :: n
    end function ifpm_approx_size

    function ifpm_approx_sources(a) bind(C, name="ifpm_approx_sources") result(n)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: a
      integer(c_size_t) :: n
    end function ifpm_approx_sources

    function ifpm_approx_stencil_entries(a) bind(C, name="ifpm_approx_stencil_entries") &
        result(entries)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: a
      integer(c_size_t) :: entries
    end function ifpm_approx_stencil_entries

    !> The build of the hot loops this process runs, a C string: read it with ifpm_simd_path_f().
    function ifpm_simd_path() bind(C, name="ifpm_simd_path") result(path)
      import :: c_ptr
      type(c_ptr) :: path
    end function ifpm_simd_path

    ! ---- ifpm_scene.h
    !> path: NUL-terminated. c_null_ptr on failure (the reason in ifpm_last_error()).
    function ifpm_scene_load_file(path) bind(C, name="ifpm_scene_load_file") result(s)
      import :: c_ptr, c_char
      character(kind=c_char), intent(in) :: path(*)
      type(c_ptr) :: s
    end function ifpm_scene_load_file

    !> text: NUL-terminated INI text; name: NUL-terminated, or c_null_ptr for "<string>".
    function ifpm_scene_load_string(text, name) bind(C, name="ifpm_scene_load_string") result(s)
      import :: c_ptr, c_char
      character(kind=c_char), intent(in) :: text(*)
      type(c_ptr), value :: name
      type(c_ptr) :: s
    end function ifpm_scene_load_string

    subroutine ifpm_scene_free(s) bind(C, name="ifpm_scene_free")
      import :: c_ptr
      type(c_ptr), value :: s
    end subroutine ifpm_scene_free

    function ifpm_scene_set(s, key, value) bind(C, name="ifpm_scene_set") result(status)
      import :: c_ptr, c_char, c_int
      type(c_ptr), value :: s
      character(kind=c_char), intent(in) :: key(*)
      character(kind=c_char), intent(in) :: value(*)
      integer(c_int) :: status
    end function ifpm_scene_set

    !> Several overrides at once: keys(count) and values(count) are arrays of c_loc() of
    !> NUL-terminated strings.
    function ifpm_scene_set_many(s, count, keys, values) bind(C, name="ifpm_scene_set_many") &
        result(status)
      import :: c_ptr, c_size_t, c_int
      type(c_ptr), value :: s
      integer(c_size_t), value :: count
      type(c_ptr), intent(in) :: keys(*)
      type(c_ptr), intent(in) :: values(*)
      integer(c_int) :: status
    end function ifpm_scene_set_many

    function ifpm_scene_get(s, key) bind(C, name="ifpm_scene_get") result(value)
      import :: c_ptr, c_char
      type(c_ptr), value :: s
      character(kind=c_char), intent(in) :: key(*)
      type(c_ptr) :: value
    end function ifpm_scene_get

    function ifpm_scene_start(s) bind(C, name="ifpm_scene_start") result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: s
      integer(c_int) :: status
    end function ifpm_scene_start

    function ifpm_scene_step(s) bind(C, name="ifpm_scene_step") result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: s
      integer(c_int) :: status
    end function ifpm_scene_step

    !> progress: c_funloc of an ifpm_scene_progress_t procedure, or c_null_funptr.
    function ifpm_scene_run(s, progress, user) bind(C, name="ifpm_scene_run") result(status)
      import :: c_ptr, c_funptr, c_int
      type(c_ptr), value :: s
      type(c_funptr), value :: progress
      type(c_ptr), value :: user
      integer(c_int) :: status
    end function ifpm_scene_run

    function ifpm_scene_write_output(s) bind(C, name="ifpm_scene_write_output") result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: s
      integer(c_int) :: status
    end function ifpm_scene_write_output

    function ifpm_scene_started(s) bind(C, name="ifpm_scene_started") result(started)
      import :: c_ptr, c_int
      type(c_ptr), value :: s
      integer(c_int) :: started
    end function ifpm_scene_started

    function ifpm_scene_dim(s) bind(C, name="ifpm_scene_dim") result(dim)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: s
      integer(c_size_t) :: dim
    end function ifpm_scene_dim

    function ifpm_scene_size(s) bind(C, name="ifpm_scene_size") result(n)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: s
      integer(c_size_t) :: n
    end function ifpm_scene_size

    function ifpm_scene_time(s) bind(C, name="ifpm_scene_time") result(t)
      import :: c_ptr, c_double
      type(c_ptr), value :: s
      real(c_double) :: t
    end function ifpm_scene_time

    function ifpm_scene_dt(s) bind(C, name="ifpm_scene_dt") result(dt)
      import :: c_ptr, c_double
      type(c_ptr), value :: s
      real(c_double) :: dt
    end function ifpm_scene_dt

    function ifpm_scene_steps_taken(s) bind(C, name="ifpm_scene_steps_taken") result(steps)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: s
      integer(c_size_t) :: steps
    end function ifpm_scene_steps_taken

    function ifpm_scene_total_steps(s) bind(C, name="ifpm_scene_total_steps") result(steps)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: s
      integer(c_size_t) :: steps
    end function ifpm_scene_total_steps

    function ifpm_scene_get_field(s, u) bind(C, name="ifpm_scene_get_field") result(status)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: s
      real(c_double), intent(out) :: u(*)
      integer(c_int) :: status
    end function ifpm_scene_get_field

    !> x: a (dim, n) array.
    function ifpm_scene_get_positions(s, x) bind(C, name="ifpm_scene_get_positions") &
        result(status)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: s
      real(c_double), intent(out) :: x(*)
      integer(c_int) :: status
    end function ifpm_scene_get_positions

    !> v: a (dim, n) array. IFPM_EINVAL for a scene that is not a flow (no [flow] section).
    function ifpm_scene_get_velocity(s, v) bind(C, name="ifpm_scene_get_velocity") &
        result(status)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: s
      real(c_double), intent(out) :: v(*)
      integer(c_int) :: status
    end function ifpm_scene_get_velocity

    !> p: n values. IFPM_EINVAL for a scene that is not a flow.
    function ifpm_scene_get_pressure(s, p) bind(C, name="ifpm_scene_get_pressure") &
        result(status)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: s
      real(c_double), intent(out) :: p(*)
      integer(c_int) :: status
    end function ifpm_scene_get_pressure

    !> rho: n values. IFPM_EINVAL for a scene that is not a flow.
    function ifpm_scene_get_density(s, rho) bind(C, name="ifpm_scene_get_density") &
        result(status)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: s
      real(c_double), intent(out) :: rho(*)
      integer(c_int) :: status
    end function ifpm_scene_get_density

    !> region: n values IFPM_SCENE_REGION_*.
    function ifpm_scene_get_regions(s, region) bind(C, name="ifpm_scene_get_regions") &
        result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: s
      integer(c_int), intent(out) :: region(*)
      integer(c_int) :: status
    end function ifpm_scene_get_regions

    function ifpm_scene_rhs(s, dudt) bind(C, name="ifpm_scene_rhs") result(status)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: s
      real(c_double), intent(out) :: dudt(*)
      integer(c_int) :: status
    end function ifpm_scene_rhs

    !> effect: one of IFPM_SCENE_DIFFUSION ... IFPM_SCENE_SHIFTING.
    function ifpm_scene_has_effect(s, effect) bind(C, name="ifpm_scene_has_effect") &
        result(has_effect)
      import :: c_ptr, c_int
      type(c_ptr), value :: s
      integer(c_int), value :: effect
      integer(c_int) :: has_effect
    end function ifpm_scene_has_effect

    function ifpm_scene_effect_name(effect) bind(C, name="ifpm_scene_effect_name") result(name)
      import :: c_ptr, c_int
      integer(c_int), value :: effect
      type(c_ptr) :: name
    end function ifpm_scene_effect_name

    !> Each output: c_loc of one integer(c_size_t) (or real(c_double) for seconds), or c_null_ptr.
    function ifpm_scene_effect_stats(s, effect, gradient_applications, laplacian_applications, &
        seconds) bind(C, name="ifpm_scene_effect_stats") result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: s
      integer(c_int), value :: effect
      type(c_ptr), value :: gradient_applications
      type(c_ptr), value :: laplacian_applications
      type(c_ptr), value :: seconds
      integer(c_int) :: status
    end function ifpm_scene_effect_stats

    !> evaluations: an integer(c_size_t) variable (C refuses NULL here); 0 for an effect the
    !> scene does not have.
    function ifpm_scene_effect_evaluations(s, effect, evaluations) &
        bind(C, name="ifpm_scene_effect_evaluations") result(status)
      import :: c_ptr, c_int, c_size_t
      type(c_ptr), value :: s
      integer(c_int), value :: effect
      integer(c_size_t), intent(out) :: evaluations
      integer(c_int) :: status
    end function ifpm_scene_effect_evaluations

    !> d: c_loc of an ifpm_scene_distribution, a C struct of callbacks with no Fortran type
    !> here (C only): from Fortran, distribute a scene with ifpm_mpi_scene_distribute_fcomm
    !> (module ifpm_mpi); c_null_ptr runs it on this process alone.
    function ifpm_scene_set_distribution(s, d) bind(C, name="ifpm_scene_set_distribution") result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: s
      type(c_ptr), value :: d
      integer(c_int) :: status
    end function ifpm_scene_set_distribution

    !> setup_bytes, step_bytes: c_loc of integer(c_size_t) variables, or c_null_ptr.
    function ifpm_scene_exchanged_bytes(s, setup_bytes, step_bytes) bind(C, name="ifpm_scene_exchanged_bytes") &
        result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: s
      type(c_ptr), value :: setup_bytes
      type(c_ptr), value :: step_bytes
      integer(c_int) :: status
    end function ifpm_scene_exchanged_bytes

    function ifpm_scene_stop(s) bind(C, name="ifpm_scene_stop") result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: s
      integer(c_int) :: status
    end function ifpm_scene_stop

    function ifpm_scene_laplacian(s) bind(C, name="ifpm_scene_laplacian") result(name)
      import :: c_ptr
      type(c_ptr), value :: s
      type(c_ptr) :: name
    end function ifpm_scene_laplacian

    function ifpm_scene_laplacian_inconsistent(s) bind(C, name="ifpm_scene_laplacian_inconsistent") &
        result(count)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: s
      integer(c_size_t) :: count
    end function ifpm_scene_laplacian_inconsistent

    function ifpm_scene_step_seconds(s) bind(C, name="ifpm_scene_step_seconds") result(seconds)
      import :: c_ptr, c_double
      type(c_ptr), value :: s
      real(c_double) :: seconds
    end function ifpm_scene_step_seconds

    function ifpm_scene_setup_seconds(s) bind(C, name="ifpm_scene_setup_seconds") &
        result(seconds)
      import :: c_ptr, c_double
      type(c_ptr), value :: s
      real(c_double) :: seconds
    end function ifpm_scene_setup_seconds

    function ifpm_scene_has_exact(s) bind(C, name="ifpm_scene_has_exact") result(has_exact)
      import :: c_ptr, c_int
      type(c_ptr), value :: s
      integer(c_int) :: has_exact
    end function ifpm_scene_has_exact

    function ifpm_scene_get_exact(s, u_exact) bind(C, name="ifpm_scene_get_exact") &
        result(status)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: s
      real(c_double), intent(out) :: u_exact(*)
      integer(c_int) :: status
    end function ifpm_scene_get_exact

    !> Each output: c_loc of one real(c_double), or c_null_ptr.
    function ifpm_scene_errors(s, l2, linf, boundary_linf) bind(C, name="ifpm_scene_errors") &
        result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: s
      type(c_ptr), value :: l2
      type(c_ptr), value :: linf
      type(c_ptr), value :: boundary_linf
      integer(c_int) :: status
    end function ifpm_scene_errors

    !> A flow's errors against [exact] (PySPH's definitions); each output: c_loc of one
    !> real(c_double), or c_null_ptr.
    function ifpm_scene_flow_errors(s, l1_velocity, linf_velocity, l1_pressure) &
        bind(C, name="ifpm_scene_flow_errors") result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: s
      type(c_ptr), value :: l1_velocity
      type(c_ptr), value :: linf_velocity
      type(c_ptr), value :: l1_pressure
      integer(c_int) :: status
    end function ifpm_scene_flow_errors

    !> counts: c_loc of a type(ifpm_scene_counts), target variable.
    function ifpm_scene_operation_counts(s, counts) bind(C, name="ifpm_scene_operation_counts") &
        result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: s
      type(c_ptr), value :: counts
      integer(c_int) :: status
    end function ifpm_scene_operation_counts
  end interface

  !> p = ifpm_particles_from_f(x): a particle set at x(dim, n), or at x(n) in 1D; volumes 1.
  !> c_null_ptr on failure, the reason in ifpm_last_error_f(). Free it with ifpm_particles_free.
  interface ifpm_particles_from_f
    module procedure particles_from_points, particles_from_line
  end interface ifpm_particles_from_f


  ! The wrappers below record the size errors they find, which the library cannot know of,
  ! through ifpm_error(): in the library's own message, thread-local, so that each thread reads
  ! its own last error and ifpm_last_error() and ifpm_last_errno() tell these errors too.
  private :: particles_from_points, particles_from_line, to_c_string, size_mismatch, &
    wrapper_error

contains

  !> Fortran copy of a NUL-terminated C string, such as ifpm_last_error() returns; "" for NULL.
  function ifpm_c_string(ptr) result(str)
    type(c_ptr), intent(in) :: ptr
    character(len=:), allocatable :: str

    call copy_c_string(ptr, str)
  end function ifpm_c_string

  ! ifpm_c_string's copy, into an argument rather than a function result: a deferred-length
  ! function result assigned to another (ifpm_last_error_f's) was copied with the length of the
  ! other thread's message when two threads called it at once (gfortran 12, seen by ASan).
  subroutine copy_c_string(ptr, str)
    type(c_ptr), intent(in) :: ptr
    character(len=:), allocatable, intent(out) :: str
    character(kind=c_char), pointer :: chars(:)
    integer :: length, i

    if (.not. c_associated(ptr)) then
      allocate(character(len=0) :: str)
      return
    end if
    ! The length is unknown until the NUL is found; only the characters before it are read.
    call c_f_pointer(ptr, chars, [huge(0)])
    do length = 0, huge(0) - 1
      if (chars(length + 1) == c_null_char) exit
    end do
    allocate(character(len=length) :: str)
    do i = 1, length
      str(i:i) = chars(i)
    end do
  end subroutine copy_c_string

  !> Message of the last error raised in the calling thread (ifpm_last_error()): the library's
  !> or a size error found by one of the _f wrappers of this module, whichever came last.
  !> "" if there was none.
  function ifpm_last_error_f() result(message)
    character(len=:), allocatable :: message

    call copy_c_string(ifpm_last_error(), message)
  end function ifpm_last_error_f

  !> Description of a status code, e.g. ifpm_strerror_f(IFPM_EDOM).
  function ifpm_strerror_f(status) result(message)
    integer(c_int), intent(in) :: status
    character(len=:), allocatable :: message

    call copy_c_string(ifpm_strerror(status), message)
  end function ifpm_strerror_f

  !> Version of the library actually linked, "MAJOR.MINOR.PATCH".
  function ifpm_version_f() result(version)
    character(len=:), allocatable :: version

    call copy_c_string(ifpm_version(), version)
  end function ifpm_version_f

  !> The build of the hot loops this process runs: "baseline", "avx2" or "avx512vl" (decided
  !> once per process from the CPU, capped by the environment variable IFPM_SIMD).
  function ifpm_simd_path_f() result(path)
    character(len=:), allocatable :: path

    call copy_c_string(ifpm_simd_path(), path)
  end function ifpm_simd_path_f

  !> A kernel by type name ("cubic_spline", "quintic_spline", "wendland_c2", "gaussian"),
  !> or c_null_ptr with the reason in ifpm_last_error_f(). Free it with ifpm_kernel_free.
  function ifpm_kernel_alloc_f(name, dim, h) result(k)
    character(len=*), intent(in) :: name
    integer, intent(in) :: dim
    real(c_double), intent(in) :: h
    type(c_ptr) :: k
    type(c_ptr) :: kernel_type

    k = c_null_ptr
    kernel_type = ifpm_kernel_type_by_name(to_c_string(name))
    if (c_associated(kernel_type)) k = ifpm_kernel_alloc(kernel_type, int(dim, c_size_t), h)
  end function ifpm_kernel_alloc_f

  !> An approximator by method name ("sph", "fpm", "ifpm"); kernel: required for sph and fpm,
  !> may be left out for ifpm. c_null_ptr on failure, the reason in ifpm_last_error_f().
  !> Set parameters, then ifpm_approx_init(a, p); free it with ifpm_approx_free.
  function ifpm_approx_alloc_f(method, dim, kernel) result(a)
    character(len=*), intent(in) :: method
    integer, intent(in) :: dim
    type(c_ptr), intent(in), optional :: kernel
    type(c_ptr) :: a
    type(c_ptr) :: method_type, k

    a = c_null_ptr
    method_type = ifpm_approx_type_by_name(to_c_string(method))
    if (c_associated(method_type)) then
      k = c_null_ptr
      if (present(kernel)) k = kernel
      a = ifpm_approx_alloc(method_type, int(dim, c_size_t), k)
    end if
  end function ifpm_approx_alloc_f

  !> Give each particle of p its own smoothing length, h(n), or, with h left out, remove them
  !> (sph and fpm then use the kernel's h again). IFPM_SUCCESS or the library's code (IFPM_EDOM
  !> naming the first bad entry, from 0); IFPM_EBADLEN if size(h) is not n. On failure the set
  !> is unchanged.
  function ifpm_particles_set_smoothing_lengths_f(p, h) result(rc)
    type(c_ptr), intent(in) :: p
    real(c_double), intent(in), optional, target, contiguous :: h(:)
    integer(c_int) :: rc

    if (present(h) .and. c_associated(p)) then
      rc = size_mismatch("ifpm_particles_set_smoothing_lengths_f", "size(h)", size(h, kind=c_size_t), &
        ifpm_particles_size(p))
      if (rc /= IFPM_SUCCESS) return
      rc = ifpm_particles_set_smoothing_lengths(p, c_loc(h))
    else
      ! removing them, or p is NULL, which the library reports
      rc = ifpm_particles_set_smoothing_lengths(p, c_null_ptr)
    end if
  end function ifpm_particles_set_smoothing_lengths_f

  !> Make the axes of p flagged .true. in periodic(dim) periodic, with periods hi(d) - lo(d)
  !> (lo(dim), hi(dim)); all .false. removes periodicity (lo and hi may then be left out).
  !> IFPM_SUCCESS or the library's code (IFPM_EINVAL naming the axis, from 0); IFPM_EBADLEN if a
  !> size is not the set's dim. On failure the set is unchanged. Added in 0.3.
  function ifpm_particles_set_periodic_f(p, periodic, lo, hi) result(rc)
    type(c_ptr), intent(in) :: p
    logical, intent(in) :: periodic(:)
    real(c_double), intent(in), optional, target, contiguous :: lo(:), hi(:)
    integer(c_int) :: rc
    integer(c_int) :: axes
    integer :: d
    type(c_ptr) :: lo_ptr, hi_ptr

    character(len=160) :: message
    integer(c_size_t) :: dim
    logical :: mismatch

    if (c_associated(p)) then
      dim = ifpm_particles_dim(p)
      mismatch = size(periodic, kind=c_size_t) /= dim
      if (present(lo)) mismatch = mismatch .or. size(lo, kind=c_size_t) /= dim
      if (present(hi)) mismatch = mismatch .or. size(hi, kind=c_size_t) /= dim
      if (mismatch) then
        write (message, '("ifpm_particles_set_periodic_f: periodic, lo and hi must have dim = ", i0, " entries")') dim
        rc = wrapper_error(trim(message))
        return
      end if
    end if
    axes = 0
    do d = 1, size(periodic)
      if (periodic(d)) axes = ior(axes, ishft(1_c_int, d - 1))
    end do
    lo_ptr = c_null_ptr
    hi_ptr = c_null_ptr
    if (present(lo)) lo_ptr = c_loc(lo)
    if (present(hi)) hi_ptr = c_loc(hi)
    rc = ifpm_particles_set_periodic(p, axes, lo_ptr, hi_ptr)
  end function ifpm_particles_set_periodic_f

  !> The concentration gradient of particle shifting into grad(dim, n): grad C_i with Lind et
  !> al.'s anti-clumping term, from the set's volumes, the kernel k's shape (and its h, unless
  !> the particles have their own lengths) and spacing, the particles' mean spacing; a shift
  !> -D grad(:, i) moves particle i towards uniform spacing. rc: IFPM_SUCCESS or the library's
  !> code (IFPM_EINVAL for a spacing not finite and > 0, IFPM_EBADLEN for a kernel of another
  !> dim); IFPM_EBADLEN if size(grad, 2) is not n or size(grad, 1) not the set's dim. Nothing
  !> is written on failure. Added in 0.3.
  subroutine ifpm_particles_concentration_gradient_f(p, k, spacing, grad, rc)
    type(c_ptr), intent(in) :: p, k
    real(c_double), intent(in) :: spacing
    real(c_double), intent(inout) :: grad(:, :)  ! inout, not out: grad keeps its values on failure
    integer(c_int), intent(out) :: rc
    real(c_double) :: never_written(1)
    character(len=160) :: message

    if (.not. c_associated(p)) then
      ! NULL: the library reports it, writing nothing.
      rc = ifpm_particles_concentration_gradient(p, k, spacing, never_written)
      return
    end if
    rc = size_mismatch("ifpm_particles_concentration_gradient_f", "size(grad, 2)", &
      size(grad, 2, kind=c_size_t), ifpm_particles_size(p))
    if (rc /= IFPM_SUCCESS) return
    if (size(grad, 1, kind=c_size_t) /= ifpm_particles_dim(p)) then
      write (message, '("ifpm_particles_concentration_gradient_f: size(grad, 1) is ", i0, &
        &", must be the dimension ", i0)') size(grad, 1), ifpm_particles_dim(p)
      rc = wrapper_error(message)
      return
    end if
    rc = ifpm_particles_concentration_gradient(p, k, spacing, grad)
  end subroutine ifpm_particles_concentration_gradient_f

  !> Apply an initialised approximator a to the field f(n): value(n) and grad(dim, n), each
  !> optional (after ifpm_init_targets_f: f at the n sources, value(m) and grad(dim, m)). rc: IFPM_SUCCESS or the library's code; IFPM_EBADLEN if size(f), size(value) or
  !> size(grad, 2) is not n or size(grad, 1) is not the approximator's dim. Nothing is written
  !> on failure.
  subroutine ifpm_apply_f(a, f, value, grad, rc)
    type(c_ptr), intent(in) :: a
    real(c_double), intent(in) :: f(:)
    real(c_double), intent(inout), optional, target, contiguous :: value(:)
    real(c_double), intent(inout), optional, target, contiguous :: grad(:, :)
    integer(c_int), intent(out) :: rc
    type(c_ptr) :: value_ptr, grad_ptr
    integer(c_size_t) :: n
    character(len=128) :: message

    n = ifpm_approx_size(a)
    if (n == 0) then
      ! NULL or not initialised: the library reports which, writing nothing.
      rc = ifpm_approx_apply(a, f, c_null_ptr, c_null_ptr)
      return
    end if
    rc = size_mismatch("ifpm_apply_f", "size(f)", size(f, kind=c_size_t), ifpm_approx_sources(a))
    if (rc /= IFPM_SUCCESS) return
    value_ptr = c_null_ptr
    if (present(value)) then
      rc = size_mismatch("ifpm_apply_f", "size(value)", size(value, kind=c_size_t), n)
      if (rc /= IFPM_SUCCESS) return
      value_ptr = c_loc(value)
    end if
    grad_ptr = c_null_ptr
    if (present(grad)) then
      rc = size_mismatch("ifpm_apply_f", "size(grad, 2)", size(grad, 2, kind=c_size_t), n)
      if (rc /= IFPM_SUCCESS) return
      if (size(grad, 1, kind=c_size_t) /= ifpm_approx_dim(a)) then
        write (message, '("ifpm_apply_f: size(grad, 1) is ", i0, ", must be the dimension ", &
          &i0)') size(grad, 1), ifpm_approx_dim(a)
        rc = wrapper_error(message)
        return
      end if
      grad_ptr = c_loc(grad)
    end if
    rc = ifpm_approx_apply(a, f, value_ptr, grad_ptr)
  end subroutine ifpm_apply_f

  !> The Hessian of the field f(n) from a plan of order 2: hess(dim*(dim+1)/2, n), upper
  !> triangle row by row (2D xx xy yy; 3D xx xy xz yy yz zz). rc: IFPM_SUCCESS or the library's
  !> code (IFPM_EINVAL at order 1); IFPM_EBADLEN if size(f) or size(hess, 2) is not n or
  !> size(hess, 1) is not dim*(dim+1)/2. Nothing is written on failure.
  subroutine ifpm_apply_hessian_f(a, f, hess, rc)
    type(c_ptr), intent(in) :: a
    real(c_double), intent(in) :: f(:)
    real(c_double), intent(inout), contiguous :: hess(:, :)
    integer(c_int), intent(out) :: rc
    integer(c_size_t) :: n, components
    character(len=128) :: message

    n = ifpm_approx_size(a)
    if (n == 0) then
      ! NULL or not initialised: the library reports which, writing nothing.
      rc = ifpm_approx_apply_hessian(a, f, hess)
      return
    end if
    rc = size_mismatch("ifpm_apply_hessian_f", "size(f)", size(f, kind=c_size_t), ifpm_approx_sources(a))
    if (rc /= IFPM_SUCCESS) return
    rc = size_mismatch("ifpm_apply_hessian_f", "size(hess, 2)", size(hess, 2, kind=c_size_t), n)
    if (rc /= IFPM_SUCCESS) return
    components = ifpm_approx_dim(a) * (ifpm_approx_dim(a) + 1) / 2
    if (size(hess, 1, kind=c_size_t) /= components) then
      write (message, '("ifpm_apply_hessian_f: size(hess, 1) is ", i0, ", must be dim(dim+1)/2 = ", &
        &i0)') size(hess, 1), components
      rc = wrapper_error(message)
      return
    end if
    rc = ifpm_approx_apply_hessian(a, f, hess)
  end subroutine ifpm_apply_hessian_f

  !> The Laplacian of an initialised approximator (IFPM_PARAM_LAPLACIAN) applied to the field
  !> f(n): lap(n), or lap(m) after ifpm_init_targets_f with owned = m. rc: IFPM_SUCCESS or the
  !> library's code; IFPM_EBADLEN if size(f) is not n or size(lap) not the number of rows.
  !> Nothing is written on failure.
  subroutine ifpm_apply_laplacian_f(a, f, lap, rc)
    type(c_ptr), intent(in) :: a
    real(c_double), intent(in) :: f(:)
    real(c_double), intent(inout) :: lap(:)
    integer(c_int), intent(out) :: rc
    integer(c_size_t) :: n

    n = ifpm_approx_size(a)
    if (n == 0) then
      ! NULL or not initialised: the library reports which, writing nothing.
      rc = ifpm_approx_apply_laplacian(a, f, lap)
      return
    end if
    rc = size_mismatch("ifpm_apply_laplacian_f", "size(f)", size(f, kind=c_size_t), ifpm_approx_sources(a))
    if (rc /= IFPM_SUCCESS) return
    rc = size_mismatch("ifpm_apply_laplacian_f", "size(lap)", size(lap, kind=c_size_t), n)
    if (rc /= IFPM_SUCCESS) return
    rc = ifpm_approx_apply_laplacian(a, f, lap)
  end subroutine ifpm_apply_laplacian_f

  !> Plan a to evaluate from the particles of sources at targets(dim, m), or, with owned = m
  !> instead, at the first m particles (owned first; rows equal to a full init's). apply then
  !> reads n source values and writes m rows. rc: IFPM_SUCCESS or the library's code;
  !> IFPM_EBADLEN if size(targets, 1) is not the dimension; IFPM_EINVAL if neither or both of
  !> targets and owned are given.
  subroutine ifpm_init_targets_f(a, sources, rc, targets, owned)
    type(c_ptr), intent(in) :: a, sources
    integer(c_int), intent(out) :: rc
    real(c_double), intent(in), optional, target, contiguous :: targets(:, :)
    integer, intent(in), optional :: owned
    character(len=160) :: message

    if (present(targets) .eqv. present(owned)) then
      rc = wrapper_error("ifpm_init_targets_f: give targets or owned, not both or neither", IFPM_EINVAL)
      return
    end if
    if (present(owned)) then
      rc = ifpm_approx_init_targets(a, sources, c_null_ptr, int(owned, c_size_t))
    else
      if (size(targets, 1, kind=c_size_t) /= ifpm_approx_dim(a)) then
        write (message, '("ifpm_init_targets_f: size(targets, 1) is ", i0, ", must be the dimension ", &
          &i0)') size(targets, 1), ifpm_approx_dim(a)
        rc = wrapper_error(message)
        return
      end if
      rc = ifpm_approx_init_targets(a, sources, c_loc(targets), size(targets, 2, kind=c_size_t))
    end if
  end subroutine ifpm_init_targets_f

  !> Apply a to k fields at once, f(k, n) (a velocity v(dim, n) is k = dim): value(k, n) and
  !> grad(dim, k, n), each optional; grad(d, c, i) is the derivative of field c along x_d.
  !> Equal, bit for bit, to k calls of ifpm_apply_f. rc: IFPM_SUCCESS or the library's code;
  !> IFPM_EBADLEN if a shape does not match. Nothing is written on failure.
  subroutine ifpm_apply_many_f(a, f, value, grad, rc)
    type(c_ptr), intent(in) :: a
    real(c_double), intent(in), contiguous :: f(:, :)
    real(c_double), intent(inout), optional, target, contiguous :: value(:, :)
    real(c_double), intent(inout), optional, target, contiguous :: grad(:, :, :)
    integer(c_int), intent(out) :: rc
    type(c_ptr) :: value_ptr, grad_ptr
    integer(c_size_t) :: n, k
    character(len=160) :: message

    n = ifpm_approx_size(a)
    k = size(f, 1, kind=c_size_t)
    if (n == 0) then
      ! NULL or not initialised: the library reports which, writing nothing.
      rc = ifpm_approx_apply_many(a, k, f, c_null_ptr, c_null_ptr)
      return
    end if
    rc = size_mismatch("ifpm_apply_many_f", "size(f, 2)", size(f, 2, kind=c_size_t), ifpm_approx_sources(a))
    if (rc /= IFPM_SUCCESS) return
    value_ptr = c_null_ptr
    if (present(value)) then
      if (any(shape(value, kind=c_size_t) /= [k, n])) then
        write (message, '("ifpm_apply_many_f: value has shape (", i0, ", ", i0, "), must be (", i0, &
          &", ", i0, ")")') size(value, 1), size(value, 2), k, n
        rc = wrapper_error(message)
        return
      end if
      value_ptr = c_loc(value)
    end if
    grad_ptr = c_null_ptr
    if (present(grad)) then
      if (any(shape(grad, kind=c_size_t) /= [ifpm_approx_dim(a), k, n])) then
        write (message, '("ifpm_apply_many_f: grad has shape (", i0, ", ", i0, ", ", i0, &
          &"), must be (", i0, ", ", i0, ", ", i0, ")")') size(grad, 1), size(grad, 2), size(grad, 3), &
          ifpm_approx_dim(a), k, n
        rc = wrapper_error(message)
        return
      end if
      grad_ptr = c_loc(grad)
    end if
    rc = ifpm_approx_apply_many(a, k, f, value_ptr, grad_ptr)
  end subroutine ifpm_apply_many_f

  !> Diagnostics of the last init of a: cond(n) condition numbers and flags(n) IFPM_FLAG_* bits,
  !> each optional. rc: IFPM_SUCCESS or the library's code; IFPM_EBADLEN if a size is not n.
  subroutine ifpm_diagnostics_f(a, cond, flags, rc)
    type(c_ptr), intent(in) :: a
    real(c_double), intent(inout), optional, target, contiguous :: cond(:)
    integer(c_int), intent(inout), optional, target, contiguous :: flags(:)
    integer(c_int), intent(out) :: rc
    type(c_ptr) :: cond_ptr, flags_ptr
    integer(c_size_t) :: n

    n = ifpm_approx_size(a)
    cond_ptr = c_null_ptr
    flags_ptr = c_null_ptr
    ! With n = 0 (NULL or not initialised) the library reports which, writing nothing.
    if (n > 0) then
      if (present(cond)) then
        rc = size_mismatch("ifpm_diagnostics_f", "size(cond)", size(cond, kind=c_size_t), n)
        if (rc /= IFPM_SUCCESS) return
        cond_ptr = c_loc(cond)
      end if
      if (present(flags)) then
        rc = size_mismatch("ifpm_diagnostics_f", "size(flags)", size(flags, kind=c_size_t), n)
        if (rc /= IFPM_SUCCESS) return
        flags_ptr = c_loc(flags)
      end if
    end if
    rc = ifpm_approx_diagnostics(a, cond_ptr, flags_ptr)
  end subroutine ifpm_diagnostics_f

  !> A scene from INI text, its lines separated by new_line('a'), checked completely; nothing is
  !> run. name: the name in error messages ("<string>" if left out). c_null_ptr on failure, the
  !> reason in ifpm_last_error_f(). Free it with ifpm_scene_free.
  function ifpm_scene_load_string_f(text, name) result(s)
    character(len=*), intent(in) :: text
    character(len=*), intent(in), optional :: name
    type(c_ptr) :: s
    ! A variable, so that c_loc can point at it: C takes a pointer here, NULL for no name.
    character(kind=c_char, len=:), allocatable, target :: c_name
    type(c_ptr) :: name_ptr

    name_ptr = c_null_ptr
    if (present(name)) then
      c_name = to_c_string(name)
      name_ptr = c_loc(c_name)
    end if
    s = ifpm_scene_load_string(to_c_string(text), name_ptr)
  end function ifpm_scene_load_string_f

  !> A scene from an INI file (doc/scenes.md), checked completely; nothing is run. c_null_ptr on
  !> failure, the reason (file, line and key) in ifpm_last_error_f(). Free it with
  !> ifpm_scene_free.
  function ifpm_scene_load_file_f(path) result(s)
    character(len=*), intent(in) :: path
    type(c_ptr) :: s

    s = ifpm_scene_load_file(to_c_string(path))
  end function ifpm_scene_load_file_f

  !> Override the key "section.key" (e.g. "effects.diffusion") before the scene starts, as if
  !> the file had said value; "" removes an optional key. IFPM_SUCCESS or the library's code:
  !> IFPM_EINVAL for an unknown key or a refused value (the scene is left as it was),
  !> IFPM_ESTATE once the scene has started.
  function ifpm_scene_set_f(s, key, value) result(rc)
    type(c_ptr), intent(in) :: s
    character(len=*), intent(in) :: key, value
    integer(c_int) :: rc

    rc = ifpm_scene_set(s, to_c_string(key), to_c_string(value))
  end function ifpm_scene_set_f

  !> The value of "section.key" as the scene uses it, defaults included (e.g. "fpm" for
  !> "scene.method"); "" for an unknown key or an optional key not given.
  function ifpm_scene_get_f(s, key) result(value)
    type(c_ptr), intent(in) :: s
    character(len=*), intent(in) :: key
    character(len=:), allocatable :: value

    call copy_c_string(ifpm_scene_get(s, to_c_string(key)), value)
  end function ifpm_scene_get_f

  !> How diffusion's Laplacian is formed: "positive", "brookshaw" or "div_grad"; "" for a scene
  !> without diffusion (or c_null_ptr).
  function ifpm_scene_laplacian_f(s) result(name)
    type(c_ptr), intent(in) :: s
    character(len=:), allocatable :: name

    call copy_c_string(ifpm_scene_laplacian(s), name)
  end function ifpm_scene_laplacian_f

  !> Copy the field of a started scene into u(n), n = ifpm_scene_size(s), in particle order.
  !> rc: IFPM_SUCCESS or the library's code (IFPM_ESTATE before the scene started, IFPM_EINVAL
  !> for a flow, which has no scalar field); IFPM_EBADLEN if size(u) is not n. Nothing is
  !> written on failure.
  subroutine ifpm_scene_get_field_f(s, u, rc)
    type(c_ptr), intent(in) :: s
    real(c_double), intent(inout) :: u(:)  ! inout, not out: u keeps its values on failure
    integer(c_int), intent(out) :: rc
    integer(c_size_t) :: n
    real(c_double) :: never_written(1)

    n = ifpm_scene_size(s)
    if (n == 0) then
      ! NULL or not started: the library reports which, writing nothing. (u itself could be
      ! empty, which C may see as NULL and report as that instead.)
      rc = ifpm_scene_get_field(s, never_written)
      return
    end if
    rc = size_mismatch("ifpm_scene_get_field_f", "size(u)", size(u, kind=c_size_t), n)
    if (rc /= IFPM_SUCCESS) return
    rc = ifpm_scene_get_field(s, u)
  end subroutine ifpm_scene_get_field_f

  !> Copy the positions of a started scene into x(dim, n) (point-major, as C lays them out).
  !> rc: IFPM_SUCCESS or the library's code (IFPM_ESTATE before the scene started);
  !> IFPM_EBADLEN if size(x, 2) is not n or size(x, 1) is not ifpm_scene_dim(s). Nothing is
  !> written on failure.
  subroutine ifpm_scene_get_positions_f(s, x, rc)
    type(c_ptr), intent(in) :: s
    real(c_double), intent(inout) :: x(:, :)  ! inout, not out: x keeps its values on failure
    integer(c_int), intent(out) :: rc
    integer(c_size_t) :: n
    real(c_double) :: never_written(1)
    character(len=128) :: message

    n = ifpm_scene_size(s)
    if (n == 0) then
      ! NULL or not started: the library reports which, writing nothing.
      rc = ifpm_scene_get_positions(s, never_written)
      return
    end if
    rc = size_mismatch("ifpm_scene_get_positions_f", "size(x, 2)", size(x, 2, kind=c_size_t), n)
    if (rc /= IFPM_SUCCESS) return
    if (size(x, 1, kind=c_size_t) /= ifpm_scene_dim(s)) then
      write (message, '("ifpm_scene_get_positions_f: size(x, 1) is ", i0, &
        &", must be the dimension ", i0)') size(x, 1), ifpm_scene_dim(s)
      rc = wrapper_error(message)
      return
    end if
    rc = ifpm_scene_get_positions(s, x)
  end subroutine ifpm_scene_get_positions_f

  !> Copy the velocities of a started flow (a scene with a [flow] section) into v(dim, n), as
  !> the positions. rc: IFPM_SUCCESS or the library's code (IFPM_EINVAL for a scene that is not
  !> a flow, IFPM_ESTATE before the scene started); IFPM_EBADLEN if size(v, 2) is not n or
  !> size(v, 1) is not ifpm_scene_dim(s). Nothing is written on failure.
  subroutine ifpm_scene_get_velocity_f(s, v, rc)
    type(c_ptr), intent(in) :: s
    real(c_double), intent(inout) :: v(:, :)  ! inout, not out: v keeps its values on failure
    integer(c_int), intent(out) :: rc
    integer(c_size_t) :: n
    real(c_double) :: never_written(1)
    character(len=128) :: message

    n = ifpm_scene_size(s)
    if (n == 0) then
      ! NULL or not started: the library reports which, writing nothing.
      rc = ifpm_scene_get_velocity(s, never_written)
      return
    end if
    rc = size_mismatch("ifpm_scene_get_velocity_f", "size(v, 2)", size(v, 2, kind=c_size_t), n)
    if (rc /= IFPM_SUCCESS) return
    if (size(v, 1, kind=c_size_t) /= ifpm_scene_dim(s)) then
      write (message, '("ifpm_scene_get_velocity_f: size(v, 1) is ", i0, &
        &", must be the dimension ", i0)') size(v, 1), ifpm_scene_dim(s)
      rc = wrapper_error(message)
      return
    end if
    rc = ifpm_scene_get_velocity(s, v)
  end subroutine ifpm_scene_get_velocity_f

  !> Copy the pressures of a started flow, from its equation of state (0 without [effects]
  !> pressure), into p(n). rc: as for ifpm_scene_get_velocity_f; IFPM_EBADLEN if size(p) is
  !> not n. Nothing is written on failure.
  subroutine ifpm_scene_get_pressure_f(s, p, rc)
    type(c_ptr), intent(in) :: s
    real(c_double), intent(inout) :: p(:)  ! inout, not out: p keeps its values on failure
    integer(c_int), intent(out) :: rc
    integer(c_size_t) :: n
    real(c_double) :: never_written(1)

    n = ifpm_scene_size(s)
    if (n == 0) then
      ! NULL or not started: the library reports which, writing nothing.
      rc = ifpm_scene_get_pressure(s, never_written)
      return
    end if
    rc = size_mismatch("ifpm_scene_get_pressure_f", "size(p)", size(p, kind=c_size_t), n)
    if (rc /= IFPM_SUCCESS) return
    rc = ifpm_scene_get_pressure(s, p)
  end subroutine ifpm_scene_get_pressure_f

  !> Copy the densities of a started flow into rho(n). rc: as for ifpm_scene_get_velocity_f;
  !> IFPM_EBADLEN if size(rho) is not n. Nothing is written on failure.
  subroutine ifpm_scene_get_density_f(s, rho, rc)
    type(c_ptr), intent(in) :: s
    real(c_double), intent(inout) :: rho(:)  ! inout, not out: rho keeps its values on failure
    integer(c_int), intent(out) :: rc
    integer(c_size_t) :: n
    real(c_double) :: never_written(1)

    n = ifpm_scene_size(s)
    if (n == 0) then
      ! NULL or not started: the library reports which, writing nothing.
      rc = ifpm_scene_get_density(s, never_written)
      return
    end if
    rc = size_mismatch("ifpm_scene_get_density_f", "size(rho)", size(rho, kind=c_size_t), n)
    if (rc /= IFPM_SUCCESS) return
    rc = ifpm_scene_get_density(s, rho)
  end subroutine ifpm_scene_get_density_f

  !> Copy the exact solution (output.exact) at the particles at the current time into u(n).
  !> rc: IFPM_SUCCESS or the library's code (IFPM_EINVAL for a scene without output.exact,
  !> IFPM_ESTATE before it started, IFPM_EDOM for NaN or Inf); IFPM_EBADLEN if size(u) is not
  !> n. Nothing is written on failure.
  subroutine ifpm_scene_get_exact_f(s, u, rc)
    type(c_ptr), intent(in) :: s
    real(c_double), intent(inout) :: u(:)  ! inout, not out: u keeps its values on failure
    integer(c_int), intent(out) :: rc
    integer(c_size_t) :: n
    real(c_double) :: never_written(1)

    n = ifpm_scene_size(s)
    if (n == 0) then
      ! NULL or not started: the library reports which, writing nothing.
      rc = ifpm_scene_get_exact(s, never_written)
      return
    end if
    rc = size_mismatch("ifpm_scene_get_exact_f", "size(u)", size(u, kind=c_size_t), n)
    if (rc /= IFPM_SUCCESS) return
    rc = ifpm_scene_get_exact(s, u)
  end subroutine ifpm_scene_get_exact_f

  !> Errors of the field against output.exact at the current time, relative to max |exact|:
  !> l2 (RMS), linf (max) and near_boundary (linf over the particles next to the boundary band),
  !> each optional. rc: IFPM_SUCCESS or the library's code, as for ifpm_scene_get_exact_f.
  subroutine ifpm_scene_errors_f(s, l2, linf, near_boundary, rc)
    type(c_ptr), intent(in) :: s
    real(c_double), intent(out), optional, target :: l2, linf, near_boundary
    integer(c_int), intent(out) :: rc
    type(c_ptr) :: l2_ptr, linf_ptr, near_boundary_ptr

    l2_ptr = c_null_ptr
    if (present(l2)) l2_ptr = c_loc(l2)
    linf_ptr = c_null_ptr
    if (present(linf)) linf_ptr = c_loc(linf)
    near_boundary_ptr = c_null_ptr
    if (present(near_boundary)) near_boundary_ptr = c_loc(near_boundary)
    rc = ifpm_scene_errors(s, l2_ptr, linf_ptr, near_boundary_ptr)
  end subroutine ifpm_scene_errors_f

  !> A flow's errors against [exact] at the current time (PySPH's definitions: l1 and linf of
  !> the speeds, l1 of the pressure), each optional; one asked for whose [exact] expressions the
  !> flow lacks is refused with IFPM_EINVAL. rc: IFPM_SUCCESS or the library's code.
  subroutine ifpm_scene_flow_errors_f(s, l1_velocity, linf_velocity, l1_pressure, rc)
    type(c_ptr), intent(in) :: s
    real(c_double), intent(out), optional, target :: l1_velocity, linf_velocity, l1_pressure
    integer(c_int), intent(out) :: rc
    type(c_ptr) :: l1_ptr, linf_ptr, pressure_ptr

    l1_ptr = c_null_ptr
    if (present(l1_velocity)) l1_ptr = c_loc(l1_velocity)
    linf_ptr = c_null_ptr
    if (present(linf_velocity)) linf_ptr = c_loc(linf_velocity)
    pressure_ptr = c_null_ptr
    if (present(l1_pressure)) pressure_ptr = c_loc(l1_pressure)
    rc = ifpm_scene_flow_errors(s, l1_ptr, linf_ptr, pressure_ptr)
  end subroutine ifpm_scene_flow_errors_f

  function particles_from_points(x) result(p)
    real(c_double), intent(in) :: x(:, :)
    type(c_ptr) :: p

    p = ifpm_particles_alloc(int(size(x, 1), c_size_t), int(size(x, 2), c_size_t))
    if (.not. c_associated(p)) return
    if (ifpm_particles_set_positions(p, x) /= IFPM_SUCCESS) then
      call ifpm_particles_free(p)
      p = c_null_ptr
    end if
  end function particles_from_points

  function particles_from_line(x) result(p)
    real(c_double), intent(in) :: x(:)
    type(c_ptr) :: p

    p = particles_from_points(reshape(x, [1, size(x)]))
  end function particles_from_line

  ! name without trailing blanks, NUL-terminated, for a character(kind=c_char) :: name(*) dummy.
  function to_c_string(name) result(c_name)
    character(len=*), intent(in) :: name
    character(kind=c_char, len=:), allocatable :: c_name

    c_name = trim(name) // c_null_char
  end function to_c_string

  ! IFPM_SUCCESS if got == expected, else IFPM_EBADLEN with a message naming the argument.
  function size_mismatch(function_name, argument, got, expected) result(rc)
    character(len=*), intent(in) :: function_name, argument
    integer(c_size_t), intent(in) :: got, expected
    integer(c_int) :: rc
    character(len=256) :: message

    rc = IFPM_SUCCESS
    if (got == expected) return
    write (message, '(a, ": ", a, " is ", i0, ", must be ", i0, ", the number of particles")') &
      function_name, argument, got, expected
    rc = wrapper_error(message)
  end function size_mismatch

  ! Record an error found here as the calling thread's last error, in the library's message
  ! (the error handler sees it too, with this file and line 0); returns code, IFPM_EBADLEN if
  ! left out.
  function wrapper_error(message, code) result(rc)
    character(len=*), intent(in) :: message
    integer(c_int), intent(in), optional :: code
    integer(c_int) :: rc

    rc = IFPM_EBADLEN
    if (present(code)) rc = code
    rc = ifpm_error(to_c_string(message), to_c_string("ifpm.f90"), 0_c_int, rc)
  end function wrapper_error

end module ifpm
