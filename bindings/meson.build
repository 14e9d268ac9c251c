subdir('python')
subdir('fortran')
