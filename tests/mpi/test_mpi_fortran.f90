! Tests of the Fortran module ifpm_mpi under mpirun -np P (P = 1, 2, 3): SPH, FPM and IFPM in
! 2D on 300 random points split unevenly over the ranks, against the serial module ifpm on the
! union, and FPM's apply_many of 3 fields; the communicator as `use mpi`'s integer handle;
! errors agreed by every rank (a parameter refused on one rank, a wrapper's size check failing
! on one rank, an unknown method, MPI_COMM_NULL); a scene distributed against one process. Every rank computes the serial answer on the whole union and checks
! its own particles; rank 0 prints one line per case for the verdict of all ranks,
! "[       OK ] name" or "[  FAILED  ] name: why" (the format tools/test_summary.py counts).
! stop 1 on every rank if any case failed.

! Cases and their verdicts, agreed over MPI_COMM_WORLD.
module mpi_test_support
  use, intrinsic :: iso_c_binding, only: c_double
  use mpi
  use test_checks, only: check, check_near, case_ok, case_detail
  implicit none
  private
  public :: check, check_near, case_done, failures, rank, ranks

  integer :: rank = 0, ranks = 1
  integer :: failures = 0

contains

  ! The case failed if it failed on any rank; rank 0 reports it, with the lowest failing
  ! rank's reason.
  subroutine case_done(name)
    character(len=*), intent(in) :: name
    integer :: mine, first, ierr

    mine = ranks
    if (.not. case_ok) mine = rank
    call MPI_Allreduce(mine, first, 1, MPI_INTEGER, MPI_MIN, MPI_COMM_WORLD, ierr)
    if (first < ranks) then
      call MPI_Bcast(case_detail, len(case_detail), MPI_CHARACTER, first, MPI_COMM_WORLD, ierr)
      failures = failures + 1
    end if
    if (rank == 0) then
      if (first == ranks) then
        print '("[       OK ] ", a)', name
      else
        print '("[  FAILED  ] ", a, ": rank ", i0, ": ", a)', name, first, trim(case_detail)
      end if
      flush (6)
    end if
    case_ok = .true.
    case_detail = ""
  end subroutine case_done

end module mpi_test_support

program test_mpi_fortran
  use, intrinsic :: iso_c_binding
  use mpi
  use ifpm
  use ifpm_mpi
  use mpi_test_support
  implicit none

  integer, parameter :: n = 300, dim = 2
  ! Results equal the union's to 1e-13 relative (ifpm_mpi.h), relative to the largest value
  ! (gradient component) of the serial answer.
  real(c_double), parameter :: tolerance = 1e-13_c_double
  real(c_double) :: x(dim, n), volumes(n), f(n)
  integer :: first, count, ierr

  call MPI_Init(ierr)
  call MPI_Comm_rank(MPI_COMM_WORLD, rank, ierr)
  call MPI_Comm_size(MPI_COMM_WORLD, ranks, ierr)

  call random_union()
  call split(first, count)
  call compare_with_serial("sph", .false.)
  call compare_with_serial("fpm", .true.)
  call compare_with_serial("ifpm", .false.)
  call many_fields_against_serial()
  call bad_parameter_on_one_rank()
  call wrong_size_on_one_rank()
  call unknown_method()
  call null_communicator()
  call scene_distributed()

  if (rank == 0 .and. failures > 0) print '(i0, " case(s) failed")', failures
  call MPI_Finalize(ierr)
  if (failures > 0) stop 1

contains

  ! The same points on every rank: a linear congruential generator, not random_number, whose
  ! sequence may differ between runs.
  subroutine random_union()
    integer(c_int64_t) :: state
    integer :: i, d

    state = 20261215_c_int64_t
    do i = 1, n
      do d = 1, dim
        x(d, i) = next_uniform(state)
      end do
      volumes(i) = (0.5_c_double + next_uniform(state)) / n
      f(i) = sin(1.3_c_double * x(1, i)) + 0.5_c_double * x(1, i)**2 + cos(0.7_c_double * x(2, i)) * x(1, i)
    end do
  end subroutine random_union

  ! A uniform number of [0, 1) from the top 31 bits of a 63-bit LCG (no integer overflow).
  function next_uniform(state) result(u)
    integer(c_int64_t), intent(inout) :: state
    real(c_double) :: u

    state = modulo(state * 48271_c_int64_t, 2147483647_c_int64_t)
    u = real(state, c_double) / 2147483647.0_c_double
  end function next_uniform

  ! Rank r holds union particles first .. first + count - 1, count in proportion to r + 1: the
  ! ranks hold different numbers, and the union's order is rank 0's, then rank 1's, ...
  subroutine split(first, count)
    integer, intent(out) :: first, count
    integer :: total_weight, r, at

    total_weight = ranks * (ranks + 1) / 2
    at = 1
    do r = 0, ranks - 1
      count = n * (r + 1) / total_weight
      if (r == ranks - 1) count = n + 1 - at
      if (r == rank) then
        first = at
        return
      end if
      at = at + count
    end do
  end subroutine split

  ! Value, gradient, cond and flags of this rank's particles against the serial module on the
  ! union; with_volumes passes the volumes (else both use 1).
  subroutine compare_with_serial(method, with_volumes)
    character(len=*), intent(in) :: method
    logical, intent(in) :: with_volumes
    type(c_ptr) :: kernel, p, serial, a
    real(c_double), target :: serial_value(n), serial_grad(dim, n), serial_cond(n)
    integer(c_int), target :: serial_flags(n)
    real(c_double), allocatable, target :: value(:), grad(:, :), cond(:)
    integer(c_int), allocatable, target :: flags(:)
    real(c_double) :: value_scale, grad_scale
    integer(c_int) :: rc
    integer(c_size_t) :: owned_local, owned_total, last
    character(len=:), allocatable :: name

    name = method // "_2d_against_serial"
    last = first + count - 1
    allocate(value(count), grad(dim, count), cond(count), flags(count))
    kernel = c_null_ptr
    if (method /= "ifpm") kernel = ifpm_kernel_alloc_f("cubic_spline", dim, 0.12_c_double)

    p = ifpm_particles_from_f(x)
    if (with_volumes) rc = ifpm_particles_set_volumes(p, volumes)
    serial = ifpm_approx_alloc_f(method, dim, kernel)
    rc = ifpm_approx_init(serial, p)
    call check(rc == IFPM_SUCCESS, "serial init: " // ifpm_last_error_f())
    call ifpm_apply_f(serial, f, serial_value, serial_grad, rc)
    call ifpm_diagnostics_f(serial, serial_cond, serial_flags, rc)

    ! The distributed approximator: every call below is collective, none is skipped on a rank.
    a = ifpm_mpi_approx_alloc_f(MPI_COMM_WORLD, method, dim, kernel)
    call check(c_associated(a), "ifpm_mpi_approx_alloc_f: " // ifpm_mpi_last_error_f())
    if (with_volumes) then
      call ifpm_mpi_init_f(a, x(:, first:last), rc, volumes(first:last))
    else
      call ifpm_mpi_init_f(a, x(:, first:last), rc)
    end if
    call check(rc == IFPM_SUCCESS, "ifpm_mpi_init_f: " // ifpm_mpi_last_error_f())
    call ifpm_mpi_apply_f(a, f(first:last), value, grad, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_mpi_apply_f: " // ifpm_mpi_last_error_f())
    call ifpm_mpi_diagnostics_f(a, cond, flags, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_mpi_diagnostics_f: " // ifpm_mpi_last_error_f())
    owned_local = ifpm_mpi_approx_owned(a)
    call MPI_Allreduce(owned_local, owned_total, 1, MPI_INTEGER8, MPI_SUM, MPI_COMM_WORLD, ierr)

    call check(ifpm_mpi_approx_local_size(a) == count, "local_size is not the particles passed")
    call check(ifpm_mpi_approx_dim(a) == dim, "ifpm_mpi_approx_dim")
    call check(owned_total == n, "the owned particles of all ranks are not the union")
    if (ranks == 1) call check(ifpm_mpi_approx_ghosts(a) == 0, "ghosts on a single rank")
    value_scale = maxval(abs(serial_value))
    grad_scale = maxval(abs(serial_grad))
    call check(value_scale > 0.1_c_double .and. grad_scale > 0.1_c_double, "serial answer is ~0")
    call check_near(value, serial_value(first:last), tolerance * value_scale, "value")
    call check_near(grad(1, :), serial_grad(1, first:last), tolerance * grad_scale, "grad x")
    call check_near(grad(2, :), serial_grad(2, first:last), tolerance * grad_scale, "grad y")
    call check_near(cond, serial_cond(first:last), tolerance * maxval(serial_cond), "cond")
    call check(all(flags == serial_flags(first:last)), "flags differ from the serial ones")

    call ifpm_mpi_approx_free(a)
    call ifpm_approx_free(serial)
    call ifpm_particles_free(p)
    call ifpm_kernel_free(kernel)
    call case_done(name)
  end subroutine compare_with_serial

  ! ifpm_mpi_apply_many_f on 3 fields against the serial ifpm_apply_many_f on the union and
  ! against 3 calls of ifpm_mpi_apply_f (bit for bit); a wrong grad shape on the last rank.
  subroutine many_fields_against_serial()
    integer, parameter :: k = 3
    type(c_ptr) :: kernel, p, serial, a
    real(c_double) :: fields(k, n), serial_value(k, n), serial_grad(dim, k, n)
    real(c_double), allocatable :: value(:, :), grad(:, :, :), single_value(:), single_grad(:, :), bad_grad(:, :, :)
    integer(c_int) :: rc, rc_bad
    integer(c_size_t) :: last, halo_local, halo_total, ghosts_local, ghosts_total
    integer :: c

    last = first + count - 1
    allocate(value(k, count), grad(dim, k, count), single_value(count), single_grad(dim, count))
    allocate(bad_grad(dim, k, count + merge(1, 0, rank == ranks - 1)))
    fields(1, :) = f
    fields(2, :) = x(1, :) * x(2, :)
    fields(3, :) = 3 * f - x(2, :)
    kernel = ifpm_kernel_alloc_f("cubic_spline", dim, 0.12_c_double)
    p = ifpm_particles_from_f(x)
    serial = ifpm_approx_alloc_f("fpm", dim, kernel)
    rc = ifpm_approx_init(serial, p)
    call ifpm_apply_many_f(serial, fields, serial_value, serial_grad, rc)
    call check(rc == IFPM_SUCCESS, "serial apply_many: " // ifpm_last_error_f())

    a = ifpm_mpi_approx_alloc_f(MPI_COMM_WORLD, "fpm", dim, kernel)
    call ifpm_mpi_init_f(a, x(:, first:last), rc)
    call check(rc == IFPM_SUCCESS, "ifpm_mpi_init_f: " // ifpm_mpi_last_error_f())
    call ifpm_mpi_apply_many_f(a, fields(:, first:last), value, grad, rc)
    call check(rc == IFPM_SUCCESS, "ifpm_mpi_apply_many_f: " // ifpm_mpi_last_error_f())
    call check_near(reshape(value, [k * count]), reshape(serial_value(:, first:last), [k * count]), &
      tolerance * maxval(abs(serial_value)), "apply_many value")
    call check_near(reshape(grad, [dim * k * count]), reshape(serial_grad(:, :, first:last), [dim * k * count]), &
      tolerance * maxval(abs(serial_grad)), "apply_many grad")
    do c = 1, k
      call ifpm_mpi_apply_f(a, fields(c, first:last), single_value, single_grad, rc)
      call check_near(single_value, value(c, :), 0.0_c_double, "apply_many value against a single apply")
      call check_near(reshape(single_grad, [dim * count]), reshape(grad(:, c, :), [dim * count]), 0.0_c_double, &
        "apply_many grad against a single apply")
    end do
    bad_grad = -7
    call ifpm_mpi_apply_many_f(a, fields(:, first:last), grad=bad_grad, rc=rc_bad)
    call check(rc_bad == IFPM_EBADLEN, "a wrong grad shape on the last rank: not IFPM_EBADLEN")
    call check_near(reshape(bad_grad, [size(bad_grad)]), [(-7.0_c_double, c = 1, size(bad_grad))], 0.0_c_double, &
      "grad after the failed apply_many")
    call check(index(ifpm_mpi_last_error_f(), "ifpm_mpi_apply_many_f: rank ") == 1, &
      "message: " // ifpm_mpi_last_error_f())
    halo_local = ifpm_mpi_approx_halo_size(a)
    ghosts_local = ifpm_mpi_approx_ghosts(a)
    call MPI_Allreduce(halo_local, halo_total, 1, MPI_INTEGER8, MPI_SUM, MPI_COMM_WORLD, ierr)
    call MPI_Allreduce(ghosts_local, ghosts_total, 1, MPI_INTEGER8, MPI_SUM, MPI_COMM_WORLD, ierr)
    call check(halo_total == ghosts_total, "halo items sent are not the ghosts received")
    call check(ifpm_mpi_approx_apply_bytes(a, 3_c_size_t) == 3 * ifpm_mpi_approx_apply_bytes(a, 1_c_size_t), &
      "apply_bytes(3) is not 3 apply_bytes(1)")

    call ifpm_mpi_approx_free(a)
    call ifpm_approx_free(serial)
    call ifpm_particles_free(p)
    call ifpm_kernel_free(kernel)
    call case_done("fpm_2d_many_fields_against_serial")
  end subroutine many_fields_against_serial

  ! The last rank sets COND_MAX = -1: every rank gets IFPM_EINVAL and the message naming it.
  subroutine bad_parameter_on_one_rank()
    type(c_ptr) :: kernel, a
    integer(c_int) :: rc, lowest, highest
    real(c_double) :: cond_max
    character(len=32) :: rank_text

    kernel = ifpm_kernel_alloc_f("cubic_spline", dim, 0.12_c_double)
    a = ifpm_mpi_approx_alloc_f(MPI_COMM_WORLD, "fpm", dim, kernel)
    cond_max = 1e8_c_double
    if (rank == ranks - 1) cond_max = -1
    rc = ifpm_mpi_approx_set_param(a, IFPM_PARAM_COND_MAX, cond_max)
    call MPI_Allreduce(rc, lowest, 1, MPI_INTEGER, MPI_MIN, MPI_COMM_WORLD, ierr)
    call MPI_Allreduce(rc, highest, 1, MPI_INTEGER, MPI_MAX, MPI_COMM_WORLD, ierr)
    call check(rc == IFPM_EINVAL, "set_param with COND_MAX = -1 on one rank: not IFPM_EINVAL")
    call check(lowest == highest, "the ranks returned different codes")
    call check(ifpm_mpi_last_errno() == IFPM_EINVAL, "ifpm_mpi_last_errno is not IFPM_EINVAL")
    write (rank_text, '("rank ", i0, ":")') ranks - 1
    call check(index(ifpm_mpi_last_error_f(), "ifpm_mpi_approx_set_param: " // trim(rank_text)) == 1, &
      "message does not name the rank: " // ifpm_mpi_last_error_f())
    ! The refused value left the approximator usable with its defaults.
    call ifpm_mpi_init_f(a, x(:, first:first + count - 1), rc)
    call check(rc == IFPM_SUCCESS, "init after the refused parameter: " // ifpm_mpi_last_error_f())
    call ifpm_mpi_approx_free(a)
    call ifpm_kernel_free(kernel)
    call case_done("bad_parameter_on_one_rank")
  end subroutine bad_parameter_on_one_rank

  ! Rank 0 gives apply a field one value short: every rank gets IFPM_EBADLEN (none is left
  ! waiting in the collective apply) and writes nothing.
  subroutine wrong_size_on_one_rank()
    type(c_ptr) :: kernel, a
    real(c_double), allocatable :: value(:), untouched(:), x_3d(:, :)
    integer(c_int) :: rc
    integer :: last

    last = first + count - 1
    if (rank == 0) last = last - 1
    allocate(value(count), untouched(count))
    untouched = -7
    value = untouched
    kernel = ifpm_kernel_alloc_f("cubic_spline", dim, 0.12_c_double)
    a = ifpm_mpi_approx_alloc_f(MPI_COMM_WORLD, "sph", dim, kernel)
    call ifpm_mpi_init_f(a, x(:, first:first + count - 1), rc)
    call check(rc == IFPM_SUCCESS, "init: " // ifpm_mpi_last_error_f())
    call ifpm_mpi_apply_f(a, f(first:last), value, rc=rc)
    call check(rc == IFPM_EBADLEN, "apply with a short f on rank 0: not IFPM_EBADLEN")
    call check(index(ifpm_mpi_last_error_f(), "ifpm_mpi_apply_f: rank 0: size(f) is") == 1, &
      "message: " // ifpm_mpi_last_error_f())
    call check_near(value, untouched, 0.0_c_double, "value after the failed apply")
    ! and 3D positions for a 2D approximator, on every rank
    allocate(x_3d(3, count))
    x_3d = 0.5_c_double
    call ifpm_mpi_init_f(a, x_3d, rc)
    call check(rc == IFPM_EBADLEN, "init with size(x, 1) = 3 in 2D: not IFPM_EBADLEN")
    call ifpm_mpi_approx_free(a)
    call ifpm_kernel_free(kernel)
    call case_done("wrong_size_on_one_rank")
  end subroutine wrong_size_on_one_rank

  subroutine unknown_method()
    type(c_ptr) :: a

    a = ifpm_mpi_approx_alloc_f(MPI_COMM_WORLD, "nonesuch", dim)
    call check(.not. c_associated(a), "an unknown method gave an approximator")
    call check(ifpm_mpi_last_errno() == IFPM_EINVAL, "unknown method: not IFPM_EINVAL")
    call check(index(ifpm_mpi_last_error_f(), "ifpm_mpi_approx_alloc") == 1, &
      "message: " // ifpm_mpi_last_error_f())
    call case_done("unknown_method")
  end subroutine unknown_method

  ! MPI_COMM_NULL, and a handle that names no communicator at all.
  subroutine null_communicator()
    type(c_ptr) :: a

    a = ifpm_mpi_approx_alloc_f(MPI_COMM_NULL, "ifpm", dim)
    call check(.not. c_associated(a), "MPI_COMM_NULL gave an approximator")
    call check(ifpm_mpi_last_errno() == IFPM_EINVAL, "MPI_COMM_NULL: not IFPM_EINVAL")
    call check(index(ifpm_mpi_last_error_f(), "MPI_COMM_NULL") > 0, "message: " // ifpm_mpi_last_error_f())
    a = ifpm_mpi_approx_alloc_fcomm(-5_c_int, ifpm_approx_ifpm, int(dim, c_size_t), c_null_ptr)
    call check(.not. c_associated(a), "handle -5 gave an approximator")
    call check(ifpm_mpi_last_errno() == IFPM_EINVAL, "handle -5: not IFPM_EINVAL")
    call check(index(ifpm_mpi_last_error_f(), "comm -5 is not") > 0, "message: " // ifpm_mpi_last_error_f())
    call case_done("null_communicator")
  end subroutine null_communicator

  ! A scene distributed with ifpm_mpi_scene_distribute_fcomm gives the field of one process.
  subroutine scene_distributed()
    character(len=*), parameter :: nl = new_line("a")
    character(len=*), parameter :: heat = "[scene]" // nl // "dim = 2" // nl // "method = fpm" // nl // &
        "[particles]" // nl // "layout = grid" // nl // "n = 17 17" // nl // "lo = 0 0" // nl // &
        "hi = 1 1" // nl // "[field]" // nl // "initial = sin(pi*x) * sin(pi*y)" // nl // &
        "[effects]" // nl // "diffusion = 1" // nl // "[boundary]" // nl // "dirichlet = 0" // nl // &
        "[time]" // nl // "t_end = 0.005" // nl // "integrator = rk2" // nl
    type(c_ptr) :: serial, scene
    real(c_double) :: serial_u(17 * 17), u(17 * 17)
    integer(c_int) :: rc

    serial = ifpm_scene_load_string_f(heat)
    scene = ifpm_scene_load_string_f(heat)
    call check(c_associated(serial) .and. c_associated(scene), "load: " // ifpm_last_error_f())
    rc = ifpm_scene_run(serial, c_null_funptr, c_null_ptr)
    call check(rc == IFPM_SUCCESS, "serial run: " // ifpm_last_error_f())
    rc = ifpm_mpi_scene_distribute_fcomm(scene, MPI_COMM_WORLD)
    call check(rc == IFPM_SUCCESS, "ifpm_mpi_scene_distribute_fcomm: " // ifpm_mpi_last_error_f())
    rc = ifpm_scene_run(scene, c_null_funptr, c_null_ptr)
    call check(rc == IFPM_SUCCESS, "distributed run: " // ifpm_last_error_f())
    call check(ifpm_scene_steps_taken(scene) == ifpm_scene_steps_taken(serial), "steps differ")
    rc = ifpm_scene_get_field(serial, serial_u)
    rc = ifpm_scene_get_field(scene, u)
    call check_near(u, serial_u, 1e-12_c_double * maxval(abs(serial_u)), "field")
    call ifpm_scene_free(serial)
    call ifpm_scene_free(scene)
    call case_done("scene_distributed")
  end subroutine scene_distributed

end program test_mpi_fortran
