! The last error of the module ifpm's _f wrappers is per thread, as the library's own message
! (ifpm_last_error()) is: two OpenMP threads each provoke a different error, again and again,
! wait for each other (so that both errors were raised before either is read) and each must
! read back its own message. A message kept in module state, shared by the threads, fails on
! the first round: one thread reads the other's.
! One line per case, "[       OK ] name" or "[  FAILED  ] name: why" (the cmocka format
! tools/test_summary.py counts); stop 1 if any case failed.
program test_fortran_threads
  use, intrinsic :: iso_c_binding, only: c_ptr, c_int, c_double, c_associated
  use omp_lib, only: omp_get_num_threads, omp_get_thread_num, omp_set_dynamic
  use ifpm
  use test_checks, only: check, case_ok, case_detail
  implicit none

  ! Rounds per case: enough for the threads' calls to overlap in every order many times.
  integer, parameter :: rounds = 2000
  integer, parameter :: n = 10
  integer :: failures = 0
  type(c_ptr) :: p, k, a
  real(c_double) :: x(n)
  integer :: i

  call omp_set_dynamic(.false.)  ! two threads, not fewer
  x = [(real(i, c_double), i = 0, n - 1)]
  p = ifpm_particles_from_f(x)
  k = ifpm_kernel_alloc_f("cubic_spline", 1, 1.5_c_double)
  a = ifpm_approx_alloc_f("fpm", 1, k)
  call check(c_associated(p) .and. c_associated(k) .and. c_associated(a), &
    "set-up: " // ifpm_last_error_f())
  if (case_ok) call check(ifpm_approx_init(a, p) == IFPM_SUCCESS, "init: " // ifpm_last_error_f())
  call case_done("setup")

  call two_wrapper_errors()
  call wrapper_and_library_errors()

  call ifpm_approx_free(a)
  call ifpm_kernel_free(k)
  call ifpm_particles_free(p)
  if (failures > 0) then
    print '(i0, " case(s) failed")', failures
    stop 1
  end if

contains

  ! Thread 0 passes a value array too short to ifpm_apply_f, thread 1 a flags array too long
  ! to ifpm_diagnostics_f; both are the wrappers' own size errors.
  subroutine two_wrapper_errors()
    character(len=*), parameter :: expected(0:1) = [character(len=40) :: &
      "ifpm_apply_f: size(value) is 9", "ifpm_diagnostics_f: size(flags) is 11"]
    real(c_double) :: f(n), short(n - 1), cond(n)
    integer(c_int) :: flags(n + 1), rc
    character(len=256) :: message  ! fixed length: a private allocatable has no length yet
    character(len=512) :: failure
    integer :: me, threads, round

    f = x
    !$omp parallel num_threads(2) default(none) shared(a, f) &
    !$omp   private(me, threads, round, rc, message, failure, short, cond, flags)
    me = omp_get_thread_num()
    threads = omp_get_num_threads()
    failure = ""
    if (threads /= 2) write (failure, '("ran on ", i0, " thread(s), not 2")') threads
    do round = 1, rounds
      if (threads /= 2) exit
      if (me == 0) then
        call ifpm_apply_f(a, f, value=short, rc=rc)
      else
        call ifpm_diagnostics_f(a, cond, flags, rc)
      end if
      !$omp barrier
      message = ifpm_last_error_f()
      if (len_trim(failure) == 0 .and. (rc /= IFPM_EBADLEN .or. index(message, trim(expected(me))) == 0)) &
        write (failure, '("round ", i0, ", thread ", i0, ": rc ", i0, ", read ''", a, "'', expected ''", a, "''")') &
          round, me, rc, trim(message), trim(expected(me))
      !$omp barrier
    end do
    !$omp critical (verdict)
    call check(len_trim(failure) == 0, trim(failure))
    !$omp end critical (verdict)
    !$omp end parallel
    call case_done("two_wrapper_errors_two_threads")
  end subroutine two_wrapper_errors

  ! Thread 0 raises a wrapper's size error while thread 1 raises a library error (an order the
  ! approximator refuses, on its own approximator): the library's newer message on one thread
  ! does not replace the wrapper's on the other.
  subroutine wrapper_and_library_errors()
    character(len=*), parameter :: expected(0:1) = [character(len=40) :: &
      "ifpm_apply_f: size(value) is 9", "ORDER"]
    integer(c_int), parameter :: expected_rc(0:1) = [IFPM_EBADLEN, IFPM_EINVAL]
    real(c_double) :: f(n), short(n - 1)
    type(c_ptr) :: mine
    integer(c_int) :: rc
    character(len=256) :: message  ! fixed length: a private allocatable has no length yet
    character(len=512) :: failure
    integer :: me, threads, round

    f = x
    !$omp parallel num_threads(2) default(none) shared(a, k, f) &
    !$omp   private(me, threads, round, rc, message, failure, short, mine)
    me = omp_get_thread_num()
    threads = omp_get_num_threads()
    failure = ""
    if (threads /= 2) write (failure, '("ran on ", i0, " thread(s), not 2")') threads
    mine = ifpm_approx_alloc_f("fpm", 1, k)
    do round = 1, rounds
      if (threads /= 2) exit
      if (me == 0) then
        call ifpm_apply_f(a, f, value=short, rc=rc)
      else
        rc = ifpm_approx_set_param(mine, IFPM_PARAM_ORDER, 3.0_c_double)
      end if
      !$omp barrier
      message = ifpm_last_error_f()
      if (len_trim(failure) == 0 .and. (rc /= expected_rc(me) .or. index(message, trim(expected(me))) == 0)) &
        write (failure, '("round ", i0, ", thread ", i0, ": rc ", i0, ", read ''", a, "'', expected ''", a, "''")') &
          round, me, rc, trim(message), trim(expected(me))
      !$omp barrier
    end do
    call ifpm_approx_free(mine)
    !$omp critical (verdict)
    call check(len_trim(failure) == 0, trim(failure))
    !$omp end critical (verdict)
    !$omp end parallel
    call case_done("wrapper_and_library_errors_two_threads")
  end subroutine wrapper_and_library_errors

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

end program test_fortran_threads
