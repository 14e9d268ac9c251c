# libifpm front door. The real build is meson (meson.build); this file installs what the build
# needs, configures the build directories and runs them.
#
#   make            build the library, examples and tests (build/)
#   make check      all tests: release build, ASan+UBSan build, TSan build, bounded fuzz run
#   make demo       the paper's tables and the short accuracy/cost table
#   make bench      the full accuracy/cost sweep (CSV + PNG in out/), supports' accuracy and cost,
#                   Taylor-Green flows side by side with PySPH
#   make doc        Doxygen HTML in build/doc/html
#   make install    PREFIX=/usr/local by default
#   make dist       the source tarball build/meson-dist/libifpm-X.Y.Z.tar.xz

PREFIX ?= /usr/local
BUILD ?= build
ASAN_BUILD ?= build-asan
TSAN_BUILD ?= build-tsan
FUZZ_BUILD ?= build-fuzz
FUZZ_SECONDS ?= 60
# Debian's interpreter, which has python3-numpy (a python3 earlier on PATH may not).
PYTHON ?= /usr/bin/python3
# The compilers of the TSan and fuzz builds (Debian's clang, whose libomp-dev ships Archer).
CLANG ?= clang
CLANGXX ?= clang++
export CLANG

BUILD_PACKAGES = gcc g++ make meson ninja-build pkg-config libgsl-dev libnanoflann-dev \
                 libcmocka-dev gfortran python3 python3-numpy libinih-dev libmuparser-dev
# libomp-dev: LLVM's OpenMP runtime and its Archer tool for the ThreadSanitizer build.
# libopenmpi-dev, openmpi-bin: libifpm_mpi and its tests under mpirun (suite mpi), with
# python3-mpi4py for those of the Python package's ifpm.mpi; python3-scipy for the numpy/scipy
# FPM (examples/fpm_peer.py) checked against the library and timed by make bench; cmake,
# python3-mesonpy, python3-venv, python3-pip, patchelf: the CMake and pip install tests.
# python3-vtk9: VTK's own reader checks the scene engine's .vtp frames (tests/scene/
# test_vtk_reader.py); 45 MB to download, 227 MB installed with its libraries (Qt5 among them).
# build-essential (dpkg-dev), debhelper, dh-python, lintian: test_debian builds the Debian
# packages (debian/) and checks them. doxygen: the reference must build without a warning
# (test doxygen, suite harness).
CHECK_PACKAGES = $(BUILD_PACKAGES) clang libclang-rt-14-dev libomp-dev libopenmpi-dev openmpi-bin python3-mpi4py python3-scipy cmake \
                 python3-mesonpy python3-venv python3-pip patchelf python3-vtk9 \
                 build-essential debhelper dh-python lintian doxygen
DEMO_PACKAGES = $(BUILD_PACKAGES) gnuplot-nox python3-scipy
# python3-pysph: the code people use for these flows today, timed side by side by make bench.
BENCH_PACKAGES = $(DEMO_PACKAGES) python3-pysph
DOC_PACKAGES = $(BUILD_PACKAGES) doxygen

MESON_OPTIONS = --buildtype=release --werror -Dpython_interpreter=$(PYTHON)

.PHONY: all deps check demo bench doc install dist clean

all: $(BUILD)/build.ninja
	meson compile -C $(BUILD)

deps:
	@sh tools/install-deps.sh $(BUILD_PACKAGES)

$(BUILD)/build.ninja:
	@sh tools/install-deps.sh $(BUILD_PACKAGES)
	meson setup $(BUILD) $(MESON_OPTIONS) --prefix=$(PREFIX)

# gcc's ASan and UBSan work with its libgomp, and gfortran instruments the Fortran tests too.
# -O1, as ASan's own documentation advises: the same reports, and the stage's heaviest tests
# (test_order2's convergence runs) take 1.5x less CPU time than at -O0. No MPI: its suite does
# not run under ASan (OpenMPI is not instrumented and keeps memory to its exit), and without it
# ifpm-scene is the serial command there.
# float-divide-by-zero and float-cast-overflow (a double out of an integer's range converted to
# it) are not part of gcc's -fsanitize=undefined; clang's fuzz build has the second anyway.
SANITIZE_FLOAT = -fsanitize=float-divide-by-zero,float-cast-overflow
SANITIZER_ARGS = -Dcpp_args=$(SANITIZE_FLOAT) -Dc_args=$(SANITIZE_FLOAT) \
  -Dcpp_link_args=$(SANITIZE_FLOAT) -Dc_link_args=$(SANITIZE_FLOAT)
$(ASAN_BUILD)/build.ninja:
	meson setup $(ASAN_BUILD) --buildtype=debug -Doptimization=1 --werror -Dpython_interpreter=$(PYTHON) \
	  -Db_sanitize=address,undefined -Db_lundef=false -Dopenmp=enabled -Dfortran=enabled \
	  -Dpython=enabled -Dmpi=disabled $(SANITIZER_ARGS)

# ThreadSanitizer needs LLVM's OpenMP runtime (libomp, clang's -fopenmp), not gcc's libgomp:
# libgomp's synchronisation is invisible to TSan, which then reports false races between the
# iterations of every parallel loop. libomp is not instrumented either, but LLVM's Archer tool
# (OMP_TOOL_LIBRARIES, set by tools/run-checks.sh) reports its barriers and locks to TSan.
$(TSAN_BUILD)/build.ninja:
	CC=$(CLANG) CXX=$(CLANGXX) meson setup $(TSAN_BUILD) --buildtype=debugoptimized \
	  -Db_sanitize=thread -Db_lundef=false -Dopenmp=enabled -Dfortran=disabled -Dpython=disabled \
	  -Dpython_interpreter=$(PYTHON)

$(FUZZ_BUILD)/build.ninja:
	CC=$(CLANG) CXX=$(CLANGXX) meson setup $(FUZZ_BUILD) --buildtype=debugoptimized -Dfuzz=true \
	  -Dtests=false -Dopenmp=disabled -Dfortran=disabled -Dpython=disabled \
	  -Db_sanitize=address,undefined -Db_lundef=false -Dpython_interpreter=$(PYTHON) $(SANITIZER_ARGS)

# Each stage builds its own directory; one that does not build counts as a failure.
check:
	@sh tools/install-deps.sh $(CHECK_PACKAGES)
	@sh tools/run-checks.sh $(BUILD) $(ASAN_BUILD) $(TSAN_BUILD) $(FUZZ_BUILD) $(FUZZ_SECONDS) $(PYTHON)

demo: all
	@sh tools/install-deps.sh $(DEMO_PACKAGES)
	./$(BUILD)/examples/paper_tables
	./$(BUILD)/examples/accuracy_cost --quick --out out
	./$(BUILD)/src/cli/ifpm-scene examples/scenes/heat2d.ini --compare

bench: all
	@sh tools/install-deps.sh $(BENCH_PACKAGES)
	./$(BUILD)/examples/accuracy_cost --out out
	mkdir -p out
	./$(BUILD)/examples/supports_cost 1000000 5 tests/data/plate_with_hole.nodes | tee out/supports_cost.md
	IFPM_LIBRARY=$(BUILD)/src/libifpm.so PYTHONPATH=bindings/python OMP_NUM_THREADS=1 \
	  $(PYTHON) examples/fpm_peer.py 200000 3 | tee out/fpm_peer.txt
	./$(BUILD)/examples/accuracy_cost --targets | tee out/targets.md
	./$(BUILD)/examples/init_memory 1000000 5 1 | tee out/init_memory.md
	@if [ -x $(BUILD)/examples/mpi_scaling ]; then \
	  export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMP_NUM_THREADS=1; \
	  mpirun --oversubscribe -np 1 $(BUILD)/examples/mpi_scaling 1000000 5 spatial out/mpi_base.txt && \
	  mpirun --oversubscribe -np 2 $(BUILD)/examples/mpi_scaling 1000000 5 spatial out/mpi_base.txt; \
	fi | tee out/mpi_scaling.txt
	$(PYTHON) tools/bench_taylor_green.py --ifpm-scene $(BUILD)/src/cli/ifpm-scene --threads 1 2 \
	  --out out/taylor_green_bench

# Doxygen is installed before the build is configured (again), since meson adds the doc target
# only where it finds doxygen.
doc:
	@sh tools/install-deps.sh $(DOC_PACKAGES)
	@if [ -f $(BUILD)/build.ninja ]; then meson setup --reconfigure $(BUILD); \
	 else meson setup $(BUILD) $(MESON_OPTIONS) --prefix=$(PREFIX); fi
	meson compile -C $(BUILD) doc

install: all
	meson configure $(BUILD) --prefix=$(PREFIX)
	meson install -C $(BUILD) $(if $(DESTDIR),--destdir $(DESTDIR))
	@if command -v doxygen >/dev/null 2>&1; then \
	  meson compile -C $(BUILD) doc && \
	  mkdir -p "$(DESTDIR)$(PREFIX)/share/doc/libifpm" "$(DESTDIR)$(PREFIX)/share/man" && \
	  cp -r $(BUILD)/doc/html "$(DESTDIR)$(PREFIX)/share/doc/libifpm/" && \
	  cp -r $(BUILD)/doc/man/man3 "$(DESTDIR)$(PREFIX)/share/man/"; \
	else echo "libifpm: doxygen not installed, documentation not installed (make doc installs it)"; fi

# A versioned tarball of the committed tree (build/meson-dist/libifpm-X.Y.Z.tar.xz); it builds
# and checks with this Makefile alone, offline once the Debian packages are installed, and
# dpkg-buildpackage -us -uc -b in it builds the Debian packages (test_debian does).
dist: $(BUILD)/build.ninja
	meson dist -C $(BUILD) --formats xztar --no-tests --allow-dirty

clean:
	rm -rf $(BUILD) $(ASAN_BUILD) $(TSAN_BUILD) $(FUZZ_BUILD) out
