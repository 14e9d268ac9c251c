!> Fortran interface to libifpm_mpi (ISO_C_BINDING), module ifpm_mpi: distributed approximators.
!>
!> The first part mirrors include/ifpm/ifpm_mpi.h one to one (tools/check_fortran_interface.py
!> checks it), except ifpm_mpi_approx_alloc, whose C MPI_Comm has no Fortran type: Fortran
!> passes its integer communicator handle (`use mpi`'s MPI_COMM_WORLD, or mpi_f08's
!> comm%MPI_VAL) to ifpm_mpi_approx_alloc_fcomm instead, which converts it with MPI_Comm_f2c.
!> The second part adds procedures ending in _f that take Fortran arrays and method names.
!>
!> Kinds, status codes, IFPM_PARAM_* keys, kernels and type objects come from the module ifpm,
!> which this module uses (and so gives its users too). Every function is collective over the
!> approximator's communicator and returns the same status on every rank, the _f wrappers'
!> own size checks included. Positions and gradients are point-major: x(dim, n_local).
!>
!> The module itself needs no MPI module; link with -lifpm_mpi_fortran -lifpm_fortran
!> -lifpm_mpi -lifpm and MPI's libraries (mpifort does the last).
module ifpm_mpi
  use, intrinsic :: iso_c_binding, only: c_ptr, c_int, c_size_t, c_double, c_char, c_null_ptr, &
    c_null_char, c_loc, c_associated
  use ifpm
  implicit none

  interface
    !> ifpm_mpi_approx_alloc for a Fortran communicator handle; T: ifpm_approx_sph, ... (module
    !> ifpm); k: a kernel, or c_null_ptr for ifpm_approx_ifpm. c_null_ptr on every rank on
    !> failure, the reason in ifpm_mpi_last_error().
    function ifpm_mpi_approx_alloc_fcomm(comm, T, dim, k) bind(C, name="ifpm_mpi_approx_alloc_fcomm") &
        result(a)
      import :: c_ptr, c_int, c_size_t
      integer(c_int), value :: comm
      type(c_ptr), value :: T
      integer(c_size_t), value :: dim
      type(c_ptr), value :: k
      type(c_ptr) :: a
    end function ifpm_mpi_approx_alloc_fcomm

    !> Collective over comm (a Fortran handle: MPI_COMM_WORLD, comm%MPI_VAL); s an ifpm_scene
    !> (module ifpm) not started: its derivatives run distributed over the ranks.
    function ifpm_mpi_scene_distribute_fcomm(s, comm) bind(C, name="ifpm_mpi_scene_distribute_fcomm") &
        result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: s
      integer(c_int), value :: comm
      integer(c_int) :: status
    end function ifpm_mpi_scene_distribute_fcomm

    !> Collective (frees the duplicated communicator); c_null_ptr is a no-op.
    subroutine ifpm_mpi_approx_free(a) bind(C, name="ifpm_mpi_approx_free")
      import :: c_ptr
      type(c_ptr), value :: a
    end subroutine ifpm_mpi_approx_free

    !> key: one of IFPM_PARAM_* (module ifpm). Takes effect at the next init.
    function ifpm_mpi_approx_set_param(a, key, value) bind(C, name="ifpm_mpi_approx_set_param") &
        result(status)
      import :: c_ptr, c_int, c_double
      type(c_ptr), value :: a
      integer(c_int), value :: key
      real(c_double), value :: value
      integer(c_int) :: status
    end function ifpm_mpi_approx_set_param

    !> x: the n_local particles this rank holds, x(dim, n_local) (an empty array for none);
    !> volumes: c_loc of n_local doubles, or c_null_ptr for 1.
    function ifpm_mpi_approx_init(a, n_local, x, volumes) bind(C, name="ifpm_mpi_approx_init") &
        result(status)
      import :: c_ptr, c_size_t, c_double, c_int
      type(c_ptr), value :: a
      integer(c_size_t), value :: n_local
      real(c_double), intent(in) :: x(*)
      type(c_ptr), value :: volumes
      integer(c_int) :: status
    end function ifpm_mpi_approx_init

    !> f: n_local values in the order and split of init; value: c_loc of n_local doubles or
    !> c_null_ptr; grad: c_loc of a (dim, n_local) array or c_null_ptr.
    function ifpm_mpi_approx_apply(a, f, value, grad) bind(C, name="ifpm_mpi_approx_apply") &
        result(status)
      import :: c_ptr, c_double, c_int
      type(c_ptr), value :: a
      real(c_double), intent(in) :: f(*)
      type(c_ptr), value :: value
      type(c_ptr), value :: grad
      integer(c_int) :: status
    end function ifpm_mpi_approx_apply

    !> k fields at once, f(k, n_local) (field c of particle i at f(c, i)); value: c_loc of a
    !> (k, n_local) array or c_null_ptr; grad: c_loc of a (dim, k, n_local) array or c_null_ptr.
    !> One exchange of k values per particle; k the same on every rank.
    function ifpm_mpi_approx_apply_many(a, k, f, value, grad) bind(C, name="ifpm_mpi_approx_apply_many") &
        result(status)
      import :: c_ptr, c_size_t, c_double, c_int
      type(c_ptr), value :: a
      integer(c_size_t), value :: k
      real(c_double), intent(in) :: f(*)
      type(c_ptr), value :: value
      type(c_ptr), value :: grad
      integer(c_int) :: status
    end function ifpm_mpi_approx_apply_many

    !> cond: c_loc of n_local doubles or c_null_ptr; flags: c_loc of n_local integer(c_int)
    !> or c_null_ptr.
    function ifpm_mpi_approx_diagnostics(a, cond, flags) bind(C, name="ifpm_mpi_approx_diagnostics") &
        result(status)
      import :: c_ptr, c_int
      type(c_ptr), value :: a
      type(c_ptr), value :: cond
      type(c_ptr), value :: flags
      integer(c_int) :: status
    end function ifpm_mpi_approx_diagnostics

    !> Particles this rank passed to the last init (0 before init).
    function ifpm_mpi_approx_local_size(a) bind(C, name="ifpm_mpi_approx_local_size") result(n)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: a
      integer(c_size_t) :: n
    end function ifpm_mpi_approx_local_size

    !> Particles this rank owns after balancing (0 before init).
    function ifpm_mpi_approx_owned(a) bind(C, name="ifpm_mpi_approx_owned") result(n)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: a
      integer(c_size_t) :: n
    end function ifpm_mpi_approx_owned

    !> Ghost particles this rank received for its stencils (0 before init).
    function ifpm_mpi_approx_ghosts(a) bind(C, name="ifpm_mpi_approx_ghosts") result(n)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: a
      integer(c_size_t) :: n
    end function ifpm_mpi_approx_ghosts

    !> Particles this rank sends to other ranks as their ghosts in each apply, once per
    !> receiving rank (0 before init). Not collective.
    function ifpm_mpi_approx_halo_size(a) bind(C, name="ifpm_mpi_approx_halo_size") result(n)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: a
      integer(c_size_t) :: n
    end function ifpm_mpi_approx_halo_size

    !> Bytes this rank sends to other ranks in one apply of k fields (k = 1: apply), counted
    !> from the last init's exchanges (0 before init). Not collective.
    function ifpm_mpi_approx_apply_bytes(a, k) bind(C, name="ifpm_mpi_approx_apply_bytes") result(bytes)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: a
      integer(c_size_t), value :: k
      integer(c_size_t) :: bytes
    end function ifpm_mpi_approx_apply_bytes

    function ifpm_mpi_approx_dim(a) bind(C, name="ifpm_mpi_approx_dim") result(dim)
      import :: c_ptr, c_size_t
      type(c_ptr), value :: a
      integer(c_size_t) :: dim
    end function ifpm_mpi_approx_dim

    !> Collective: every rank passes its own verdict, all get the lowest failing rank's code
    !> and message "where: rank R: reason". where, reason: NUL-terminated ("..."//c_null_char).
    function ifpm_mpi_approx_agree(a, code, where, reason) bind(C, name="ifpm_mpi_approx_agree") &
        result(status)
      import :: c_ptr, c_int, c_char
      type(c_ptr), value :: a
      integer(c_int), value :: code
      character(kind=c_char), intent(in) :: where(*)
      character(kind=c_char), intent(in) :: reason(*)
      integer(c_int) :: status
    end function ifpm_mpi_approx_agree

    !> Code of the last error of an ifpm_mpi_* function in this thread (IFPM_SUCCESS if none).
    function ifpm_mpi_last_errno() bind(C, name="ifpm_mpi_last_errno") result(code)
      import :: c_int
      integer(c_int) :: code
    end function ifpm_mpi_last_errno

    !> Message of the last error, a C string: read it with ifpm_mpi_last_error_f().
    function ifpm_mpi_last_error() bind(C, name="ifpm_mpi_last_error") result(message)
      import :: c_ptr
      type(c_ptr) :: message
    end function ifpm_mpi_last_error
  end interface

  private :: agree_sizes

contains

  !> Message of the last error of an ifpm_mpi_* function or _f wrapper in this thread, the
  !> same on every rank after a collective failure; "" if there was none.
  function ifpm_mpi_last_error_f() result(message)
    character(len=:), allocatable :: message

    message = ifpm_c_string(ifpm_mpi_last_error())
  end function ifpm_mpi_last_error_f

  !> A distributed approximator over the communicator comm (`use mpi`'s integer handle, or
  !> mpi_f08's comm%MPI_VAL) by method name ("sph", "fpm", "ifpm"); kernel: required for sph
  !> and fpm, may be left out for ifpm. Collective; method, dim and kernel the same on every
  !> rank. c_null_ptr on every rank on failure (an unknown method name is IFPM_EINVAL), the
  !> reason in ifpm_mpi_last_error_f(). Set parameters with ifpm_mpi_approx_set_param, then
  !> ifpm_mpi_init_f; free it with ifpm_mpi_approx_free.
  function ifpm_mpi_approx_alloc_f(comm, method, dim, kernel) result(a)
    integer, intent(in) :: comm
    character(len=*), intent(in) :: method
    integer, intent(in) :: dim
    type(c_ptr), intent(in), optional :: kernel
    type(c_ptr) :: a
    type(c_ptr) :: k

    k = c_null_ptr
    if (present(kernel)) k = kernel
    ! An unknown name gives a NULL type, which the collective alloc refuses on every rank.
    a = ifpm_mpi_approx_alloc_fcomm(int(comm, c_int), ifpm_approx_type_by_name(trim(method) // c_null_char), &
      int(dim, c_size_t), k)
  end function ifpm_mpi_approx_alloc_f

  !> Plan for the particles this rank holds, x(dim, n_local) (n_local may be 0 on some ranks),
  !> with volumes(n_local), or 1 if left out. Collective. rc: IFPM_SUCCESS or the library's
  !> code on every rank; IFPM_EBADLEN on every rank if on any size(x, 1) is not the
  !> approximator's dim or size(volumes) is not size(x, 2). A failed init keeps the last plan.
  subroutine ifpm_mpi_init_f(a, x, rc, volumes)
    type(c_ptr), intent(in) :: a
    real(c_double), intent(in), contiguous :: x(:, :)
    integer(c_int), intent(out) :: rc
    real(c_double), intent(in), optional, target, contiguous :: volumes(:)
    type(c_ptr) :: volumes_ptr
    character(len=160) :: reason

    reason = ""
    if (size(x, 1, kind=c_size_t) /= ifpm_mpi_approx_dim(a)) then
      write (reason, '("size(x, 1) is ", i0, ", must be the dimension ", i0)') size(x, 1), ifpm_mpi_approx_dim(a)
    else if (present(volumes)) then
      if (size(volumes) /= size(x, 2)) &
        write (reason, '("size(volumes) is ", i0, ", must be size(x, 2) = ", i0)') size(volumes), size(x, 2)
    end if
    rc = agree_sizes(a, "ifpm_mpi_init_f", reason)
    if (rc /= IFPM_SUCCESS) return
    volumes_ptr = c_null_ptr
    if (present(volumes)) volumes_ptr = c_loc(volumes)
    rc = ifpm_mpi_approx_init(a, size(x, 2, kind=c_size_t), x, volumes_ptr)
  end subroutine ifpm_mpi_init_f

  !> Apply an initialised approximator to the field f(n_local), in the order and split of init:
  !> value(n_local) and grad(dim, n_local), each optional. Collective. rc: IFPM_SUCCESS or the
  !> library's code on every rank; IFPM_EBADLEN on every rank if on any a size differs. Nothing
  !> is written on failure.
  subroutine ifpm_mpi_apply_f(a, f, value, grad, rc)
    type(c_ptr), intent(in) :: a
    real(c_double), intent(in), contiguous :: f(:)
    real(c_double), intent(inout), optional, target, contiguous :: value(:)
    real(c_double), intent(inout), optional, target, contiguous :: grad(:, :)
    integer(c_int), intent(out) :: rc
    type(c_ptr) :: value_ptr, grad_ptr
    integer(c_size_t) :: n
    character(len=160) :: reason

    ! Before init n is 0 on every rank and the library reports IFPM_ESTATE.
    n = ifpm_mpi_approx_local_size(a)
    reason = ""
    if (size(f, kind=c_size_t) /= n) then
      write (reason, '("size(f) is ", i0, ", must be ", i0, ", the particles of init")') size(f), n
    else if (present(value)) then
      if (size(value, kind=c_size_t) /= n) &
        write (reason, '("size(value) is ", i0, ", must be ", i0, ", the particles of init")') size(value), n
    end if
    if (present(grad) .and. reason == "") then
      if (size(grad, 1, kind=c_size_t) /= ifpm_mpi_approx_dim(a) .or. size(grad, 2, kind=c_size_t) /= n) &
        write (reason, '("shape(grad) is ", i0, " x ", i0, ", must be ", i0, " x ", i0)') &
          size(grad, 1), size(grad, 2), ifpm_mpi_approx_dim(a), n
    end if
    rc = agree_sizes(a, "ifpm_mpi_apply_f", reason)
    if (rc /= IFPM_SUCCESS) return
    value_ptr = c_null_ptr
    grad_ptr = c_null_ptr
    if (present(value)) value_ptr = c_loc(value)
    if (present(grad)) grad_ptr = c_loc(grad)
    rc = ifpm_mpi_approx_apply(a, f, value_ptr, grad_ptr)
  end subroutine ifpm_mpi_apply_f

  !> Apply an initialised approximator to k fields at once, f(k, n_local) (a velocity v(dim,
  !> n_local) is k = dim), in the order and split of init: value(k, n_local) and grad(dim, k,
  !> n_local), each optional; grad(d, c, i) is the derivative of field c along x_d. Equal, bit
  !> for bit, to k calls of ifpm_mpi_apply_f, with one exchange instead of k. Collective; k =
  !> size(f, 1) the same on every rank. rc: IFPM_SUCCESS or the library's code on every rank;
  !> IFPM_EBADLEN on every rank if on any a size differs. Nothing is written on failure.
  subroutine ifpm_mpi_apply_many_f(a, f, value, grad, rc)
    type(c_ptr), intent(in) :: a
    real(c_double), intent(in), contiguous :: f(:, :)
    real(c_double), intent(inout), optional, target, contiguous :: value(:, :)
    real(c_double), intent(inout), optional, target, contiguous :: grad(:, :, :)
    integer(c_int), intent(out) :: rc
    type(c_ptr) :: value_ptr, grad_ptr
    integer(c_size_t) :: n, k
    character(len=160) :: reason

    ! Before init n is 0 on every rank and the library reports IFPM_ESTATE.
    n = ifpm_mpi_approx_local_size(a)
    k = size(f, 1, kind=c_size_t)
    reason = ""
    if (size(f, 2, kind=c_size_t) /= n) then
      write (reason, '("size(f, 2) is ", i0, ", must be ", i0, ", the particles of init")') size(f, 2), n
    else if (present(value)) then
      if (any(shape(value, kind=c_size_t) /= [k, n])) &
        write (reason, '("shape(value) is ", i0, " x ", i0, ", must be ", i0, " x ", i0)') &
          size(value, 1), size(value, 2), k, n
    end if
    if (present(grad) .and. reason == "") then
      if (any(shape(grad, kind=c_size_t) /= [ifpm_mpi_approx_dim(a), k, n])) &
        write (reason, '("shape(grad) is ", i0, " x ", i0, " x ", i0, ", must be ", i0, " x ", i0, " x ", i0)') &
          size(grad, 1), size(grad, 2), size(grad, 3), ifpm_mpi_approx_dim(a), k, n
    end if
    rc = agree_sizes(a, "ifpm_mpi_apply_many_f", reason)
    if (rc /= IFPM_SUCCESS) return
    value_ptr = c_null_ptr
    grad_ptr = c_null_ptr
    if (present(value)) value_ptr = c_loc(value)
    if (present(grad)) grad_ptr = c_loc(grad)
    rc = ifpm_mpi_approx_apply_many(a, k, f, value_ptr, grad_ptr)
  end subroutine ifpm_mpi_apply_many_f

  !> Diagnostics of the last init, for this rank's particles: cond(n_local) condition numbers
  !> and flags(n_local) IFPM_FLAG_* bits, each optional. Collective. rc: IFPM_SUCCESS or the
  !> library's code on every rank; IFPM_EBADLEN on every rank if on any a size differs.
  subroutine ifpm_mpi_diagnostics_f(a, cond, flags, rc)
    type(c_ptr), intent(in) :: a
    real(c_double), intent(inout), optional, target, contiguous :: cond(:)
    integer(c_int), intent(inout), optional, target, contiguous :: flags(:)
    integer(c_int), intent(out) :: rc
    type(c_ptr) :: cond_ptr, flags_ptr
    integer(c_size_t) :: n
    character(len=160) :: reason

    n = ifpm_mpi_approx_local_size(a)
    reason = ""
    if (present(cond)) then
      if (size(cond, kind=c_size_t) /= n) &
        write (reason, '("size(cond) is ", i0, ", must be ", i0, ", the particles of init")') size(cond), n
    end if
    if (present(flags) .and. reason == "") then
      if (size(flags, kind=c_size_t) /= n) &
        write (reason, '("size(flags) is ", i0, ", must be ", i0, ", the particles of init")') size(flags), n
    end if
    rc = agree_sizes(a, "ifpm_mpi_diagnostics_f", reason)
    if (rc /= IFPM_SUCCESS) return
    cond_ptr = c_null_ptr
    flags_ptr = c_null_ptr
    if (present(cond)) cond_ptr = c_loc(cond)
    if (present(flags)) flags_ptr = c_loc(flags)
    rc = ifpm_mpi_approx_diagnostics(a, cond_ptr, flags_ptr)
  end subroutine ifpm_mpi_diagnostics_f

  ! The wrappers' size checks, agreed over the communicator: a rank that returned alone would
  ! leave the others waiting in the collective call. reason "" means this rank's sizes fit.
  function agree_sizes(a, where, reason) result(rc)
    type(c_ptr), intent(in) :: a
    character(len=*), intent(in) :: where, reason
    integer(c_int) :: rc
    integer(c_int) :: code

    code = IFPM_SUCCESS
    if (reason /= "") code = IFPM_EBADLEN
    rc = ifpm_mpi_approx_agree(a, code, where // c_null_char, trim(reason) // c_null_char)
  end function agree_sizes

end module ifpm_mpi
