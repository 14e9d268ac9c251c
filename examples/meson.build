# Short programs a user copies from; built with the library, run by make demo / make check.
quickstart_c = executable('quickstart', 'quickstart.c', dependencies : ifpm_dep)
paper_tables = executable('paper_tables', 'paper_tables.c', dependencies : [ifpm_dep, m_dep])
