# tests of the fortran area
