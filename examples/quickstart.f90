! Quick start of the Fortran module ifpm: the paper's Table 1, f = 1 sampled on ten scattered
! particles of [0, 10], approximated by SPH and by IFPM (cubic spline kernel, h = 1).
!
! Build it against an installed libifpm (ifpm.f90 first: it makes the module ifpm.mod that
! this program uses):
!
!   gfortran $(pkg-config --variable=includedir ifpm)/ifpm/fortran/ifpm.f90 quickstart.f90 \
!     $(pkg-config --libs ifpm) -o quickstart
program quickstart
  use, intrinsic :: iso_c_binding, only: c_ptr, c_double, c_int, c_associated
  use ifpm
  implicit none
  real(c_double), parameter :: x(10) = [0.3770_c_double, 2.3160_c_double, 3.9550_c_double, &
    4.8890_c_double, 6.2410_c_double, 6.7910_c_double, 7.9620_c_double, 8.8520_c_double, &
    9.1330_c_double, 9.8800_c_double]
  real(c_double) :: f(10), sph_value(10), ifpm_value(10)
  type(c_ptr) :: particles, kernel, sph, improved
  integer(c_int) :: rc
  integer :: i

  ! Particles with the paper's volumes: Voronoi cell lengths clipped to [0, 10].
  particles = ifpm_particles_from_f(x)
  call require(c_associated(particles))
  call require(ifpm_particles_volumes_voronoi1d(particles, 0.0_c_double, 10.0_c_double) &
    == IFPM_SUCCESS)
  kernel = ifpm_kernel_alloc_f("cubic_spline", 1, 1.0_c_double)
  call require(c_associated(kernel))

  ! Allocate, plan (ifpm_approx_init), then apply to as many fields as wanted.
  sph = ifpm_approx_alloc_f("sph", 1, kernel)
  improved = ifpm_approx_alloc_f("ifpm", 1)   ! IFPM needs no kernel
  call require(c_associated(sph) .and. c_associated(improved))
  call require(ifpm_approx_init(sph, particles) == IFPM_SUCCESS)
  call require(ifpm_approx_init(improved, particles) == IFPM_SUCCESS)

  f = 1
  call ifpm_apply_f(sph, f, value=sph_value, rc=rc)
  call require(rc == IFPM_SUCCESS)
  call ifpm_apply_f(improved, f, value=ifpm_value, rc=rc)
  call require(rc == IFPM_SUCCESS)

  print '(a8, 2a10, a12)', "x", "SPH", "IFPM", "IFPM - 1"
  do i = 1, size(x)
    print '(f8.4, 2f10.4, es12.2)', x(i), sph_value(i), ifpm_value(i), ifpm_value(i) - 1
  end do

  call ifpm_approx_free(sph)
  call ifpm_approx_free(improved)
  call ifpm_kernel_free(kernel)
  call ifpm_particles_free(particles)

contains

  ! Every call above returns a status or a handle; on failure, say why and stop.
  subroutine require(ok)
    logical, intent(in) :: ok

    if (.not. ok) then
      print '(a)', "ifpm: " // ifpm_last_error_f()
      stop 1
    end if
  end subroutine require

end program quickstart
