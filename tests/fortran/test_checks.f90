! What the Fortran test programs share: the verdict of the case under way, set by check and
! check_near and reported by each program's own case_done (test_fortran's for its one process,
! test_mpi_fortran's agreed over every rank), which then resets it.
module test_checks
  use, intrinsic :: iso_c_binding, only: c_double
  implicit none
  private
  public :: check, check_near, case_ok, case_detail

  logical :: case_ok = .true.
  character(len=512) :: case_detail = ""

contains

  ! Fails the case with `what` unless condition holds; the first failure's reason is kept.
  subroutine check(condition, what)
    logical, intent(in) :: condition
    character(len=*), intent(in) :: what

    if (condition .or. .not. case_ok) return
    case_ok = .false.
    case_detail = what
  end subroutine check

  ! |got - expected| <= tolerance, elementwise; names the first failing index.
  subroutine check_near(got, expected, tolerance, what)
    real(c_double), intent(in) :: got(:), expected(:)
    real(c_double), intent(in) :: tolerance
    character(len=*), intent(in) :: what
    character(len=256) :: detail
    integer :: i

    if (size(got) /= size(expected)) then
      call check(.false., what // ": sizes differ")
      return
    end if
    do i = 1, size(got)
      if (.not. abs(got(i) - expected(i)) <= tolerance) then  ! NaN fails too
        write (detail, '(a, "(", i0, ") = ", es24.16, ", expected ", es24.16, " +- ", es8.1)') &
          what, i, got(i), expected(i), tolerance
        call check(.false., trim(detail))
        return
      end if
    end do
  end subroutine check_near

end module test_checks
