# Fortran module (owned by the Fortran binding)
