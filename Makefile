# libdeform — make [all|deps|demo|test|perf|sweep|install|clean] [config=release|debug|sanitize|tsan]
config ?= release
PREFIX ?= /usr/local
BUILD := build/$(config)

CC ?= cc
CXX ?= c++
CPPFLAGS := -Ihost -Icl -Itests -I$(BUILD)/gen -D_DEFAULT_SOURCE -DCL_TARGET_OPENCL_VERSION=120
CSTD := -std=c11 -Wall -Wextra -Wshadow -Wstrict-prototypes -fPIC
ifeq ($(config),release)
  OPT := -O2 -g
else ifeq ($(config),debug)
  OPT := -O0 -g3
else ifeq ($(config),sanitize)
  OPT := -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=undefined
else ifeq ($(config),tsan)
  OPT := -O1 -g -fno-omit-frame-pointer -fsanitize=thread
else ifeq ($(config),fuzz)
  CC := clang
  CXX := clang++
  OPT := -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined,fuzzer-no-link -fno-sanitize-recover=undefined
else
  $(error config must be release, debug, sanitize, tsan or fuzz)
endif
CFLAGS_ALL := $(CSTD) $(OPT) $(CFLAGS)
LDFLAGS_ALL := $(OPT) $(LDFLAGS)
LIBS := -lOpenMeshCore -ltinygltf -llapacke -llapack -lstdc++ -lOpenCL -lm -pthread
# C++17 only for the shims in host/io/; OpenMesh's own headers trip
# -Wmaybe-uninitialized inside std::vector, so that one warning is off there.
CXXFLAGS_ALL := -std=c++17 -Wall -Wextra -Wno-maybe-uninitialized -fPIC $(OPT) $(CXXFLAGS)

# The library's wings (docs/architecture.md): one folder per capability,
# the reference at the bottom. host/support/ holds the test fixtures, in an
# archive of their own that the CLI, the tests and the benchmarks link.
WINGS := core mesh gltf skin solve edit example space weights bake ref
LIB_SRC := cl/dfcl.c $(foreach w,$(WINGS),$(sort $(wildcard host/$(w)/*.c)))
SUPPORT_SRC := $(sort $(wildcard host/support/*.c))
SUPPORT_OBJ := $(SUPPORT_SRC:%.c=$(BUILD)/obj/%.o)
LIB_CXX := host/io/openmesh_io.cpp host/io/gltf_io.cpp
KERNELS := $(sort $(wildcard kernels/*.clh)) $(sort $(wildcard kernels/*.cl))
LIB_OBJ := $(LIB_SRC:%.c=$(BUILD)/obj/%.o) $(LIB_CXX:%.cpp=$(BUILD)/obj/%.o) $(BUILD)/obj/gen/kernels_embedded.o
CLI_SRC := $(wildcard host/cli/*.c)
CLI_OBJ := $(CLI_SRC:%.c=$(BUILD)/obj/%.o)
TEST_SRC := $(filter-out tests/test_util.c,$(wildcard tests/test_*.c))
TESTS := $(TEST_SRC:tests/%.c=$(BUILD)/tests/%)
PERF_SRC := $(wildcard perf/bench_*.c)
PERFS := $(PERF_SRC:perf/%.c=$(BUILD)/perf/%)
PEERS := $(if $(wildcard /usr/include/viennacl/compressed_matrix.hpp),$(BUILD)/perf/peer_viennacl)

STATIC := $(BUILD)/libdeform.a
SUPPORT := $(BUILD)/libdfsupport.a
SHARED := $(BUILD)/libdeform.so.$(shell sed -n 's/^#define DF_VERSION_MAJOR //p' host/deform.h)
DEFORM := $(BUILD)/deform

.PHONY: all deps demo test test-run perf sweep install clean fuzz
all: $(STATIC) $(SUPPORT) $(SHARED) $(DEFORM) $(TESTS) $(PERFS)

deps:
	@sh .ci/deps

$(BUILD)/embed: cl/embed.c
	@mkdir -p $(@D)
	$(CC) -std=c11 -O1 -Wall -Wextra -o $@ $<

$(BUILD)/gen/kernels_embedded.c: $(BUILD)/embed $(KERNELS)
	@mkdir -p $(@D)
	$(BUILD)/embed $@ $(KERNELS)

$(BUILD)/obj/gen/kernels_embedded.o: $(BUILD)/gen/kernels_embedded.c
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(CFLAGS_ALL) -c -o $@ $<

$(BUILD)/obj/%.o: %.c
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(CFLAGS_ALL) -MMD -MP -c -o $@ $<

$(BUILD)/obj/%.o: %.cpp
	@mkdir -p $(@D)
	$(CXX) $(CPPFLAGS) $(CXXFLAGS_ALL) -MMD -MP -c -o $@ $<

$(STATIC): $(LIB_OBJ)
	@rm -f $@
	ar rcs $@ $^

$(SUPPORT): $(SUPPORT_OBJ)
	@rm -f $@
	ar rcs $@ $^

$(SHARED): $(LIB_OBJ)
	$(CC) -shared -Wl,-soname,$(notdir $@) $(LDFLAGS_ALL) -o $@ $^ $(LIBS)
	ln -sf $(notdir $@) $(BUILD)/libdeform.so

$(DEFORM): $(CLI_OBJ) $(SUPPORT) $(STATIC)
	$(CC) $(LDFLAGS_ALL) -o $@ $(CLI_OBJ) $(SUPPORT) $(STATIC) $(LIBS)

$(BUILD)/tests/%: $(BUILD)/obj/tests/%.o $(BUILD)/obj/tests/test_util.o $(SUPPORT) $(STATIC)
	@mkdir -p $(@D)
	$(CC) $(LDFLAGS_ALL) -o $@ $< $(BUILD)/obj/tests/test_util.o $(SUPPORT) $(STATIC) -lcmocka $(LIBS)

# Benchmarks run where they are built: let the triad use the whole machine.
$(BUILD)/obj/perf/%.o: CFLAGS_ALL += -O3 -march=native

# Peers measured next to our solvers (perf-only Debian packages, installed by
# `make perf`): CHOLMOD (C) when its header is there, ViennaCL (C++, header
# only) in a separate peer program.
HAVE_CHOLMOD := $(wildcard /usr/include/suitesparse/cholmod.h)
HAVE_VIENNACL := $(wildcard /usr/include/viennacl/compressed_matrix.hpp)
PEER_LIBS :=
ifneq ($(HAVE_CHOLMOD),)
$(BUILD)/obj/perf/bench_solve.o: CPPFLAGS += -DHAVE_CHOLMOD -I/usr/include/suitesparse
$(BUILD)/obj/perf/bench_cage.o: CPPFLAGS += -DHAVE_CHOLMOD -I/usr/include/suitesparse
PEER_LIBS += -lcholmod
endif

# bench_cage's and bench_rbf's peers are OpenMP SIMD loops of the same formula (gcc's libgomp);
# bench_rbf's in its own file, with the flags a user would give it.
$(BUILD)/obj/perf/bench_cage.o: CFLAGS_ALL += -fopenmp
$(BUILD)/obj/perf/peer_rbf.o: CFLAGS_ALL += -ffast-math -fopenmp
$(BUILD)/perf/bench_cage $(BUILD)/perf/bench_rbf: LDFLAGS_ALL += -fopenmp
$(BUILD)/perf/bench_rbf: $(BUILD)/obj/perf/peer_rbf.o
$(BUILD)/perf/bench_rbf: PEER_OBJ := $(BUILD)/obj/perf/peer_rbf.o

$(BUILD)/perf/%: $(BUILD)/obj/perf/%.o $(BUILD)/obj/perf/common.o $(SUPPORT) $(STATIC)
	@mkdir -p $(@D)
	$(CC) $(LDFLAGS_ALL) -o $@ $< $(BUILD)/obj/perf/common.o $(PEER_OBJ) $(SUPPORT) $(STATIC) $(PEER_LIBS) $(LIBS) -lpthread

# ViennaCL's CG on a matrix file written by bench_solve (C++: the peer only
# has a C++ API; nothing of libdeform is C++ outside host/io/).
$(BUILD)/perf/peer_viennacl: perf/peer_viennacl.cpp
	@mkdir -p $(@D)
	$(CXX) -std=c++17 -O3 -march=native -DVIENNACL_WITH_OPENCL -Wno-ignored-attributes -o $@ $< -lOpenCL

# The README's commands: each installs missing packages first.
demo:
	@$(MAKE) --no-print-directory deps
	@$(MAKE) --no-print-directory $(DEFORM)
	$(DEFORM) demo --out out

# make test runs the suite on the release build and again under ASan/UBSan.
TEST_BUILDS ?= build/release build/sanitize
# ThreadSanitizer: the library and the threaded tests only (tests/run.sh
# runs them with TSAN_BUILD).
TSAN_TESTS := build/tsan/tests/test_threads build/tsan/tests/test_meshfile build/tsan/tests/test_solve \
              build/tsan/tests/test_dmush build/tsan/tests/test_fitskin build/tsan/tests/test_geodesic \
              build/tsan/tests/test_weights
test:
	@$(MAKE) --no-print-directory deps
	@$(MAKE) --no-print-directory all config=release
	@$(MAKE) --no-print-directory all config=sanitize
	@$(MAKE) --no-print-directory config=tsan $(TSAN_TESTS)
	@$(MAKE) --no-print-directory test-run

test-run:
	@TSAN_BUILD=build/tsan sh tests/run.sh $(TEST_BUILDS)

perf:
	@$(MAKE) --no-print-directory deps
	@sh .ci/deps perf
	@$(MAKE) --no-print-directory $(PERFS) $(BUILD)/perf/peer_viennacl
	@mkdir -p out/perf
	$(BUILD)/perf/bench_skin --csv out/perf/skin.csv
	$(BUILD)/perf/bench_methods --csv out/perf/methods.csv
	$(BUILD)/perf/bench_solve --csv out/perf/solve.csv --peer $(BUILD)/perf/peer_viennacl
	$(BUILD)/perf/bench_rbf --csv out/perf/rbf.csv
	$(BUILD)/perf/bench_blend --csv out/perf/blend.csv
	$(BUILD)/perf/bench_body --csv out/perf/body.csv
	BUILD=$(BUILD) sh perf/bench_weights.sh
	BUILD=$(BUILD) sh perf/bench_fitskin.sh
	BUILD=$(BUILD) sh perf/bench_geodesic.sh
	/usr/bin/python3 perf/bench_bake.py --build $(BUILD) --csv out/perf/bake.csv
	@if /usr/bin/python3 -c 'import matplotlib' 2> /dev/null; then \
	  /usr/bin/python3 perf/plot.py out/perf/skin.csv out/perf/skin.png && echo "plot: out/perf/skin.png"; \
	else echo "plot skipped: apt-get install python3-matplotlib"; fi

# make sweep (issue 13): every family over its sizes with floors and peers
# (Debian's from `.ci/deps perf`, PyPI's into build/perf-venv by perf/venv.sh),
# then out/perf/summary.csv (perf/sweep.sh, perf/summary.py).
sweep:
	@$(MAKE) --no-print-directory deps
	@sh .ci/deps perf
	@sh perf/venv.sh || echo "sweep: a PyPI peer is missing; its rows say so"
	@$(MAKE) --no-print-directory $(PERFS) $(SHARED) $(BUILD)/perf/peer_viennacl
	BUILD=$(BUILD) sh perf/sweep.sh

install: $(STATIC) $(SUPPORT) $(SHARED) $(DEFORM)
	install -d $(DESTDIR)$(PREFIX)/lib $(DESTDIR)$(PREFIX)/include $(DESTDIR)$(PREFIX)/bin $(DESTDIR)$(PREFIX)/lib/pkgconfig
	install -m 644 $(STATIC) $(DESTDIR)$(PREFIX)/lib/
	install -m 755 $(SHARED) $(DESTDIR)$(PREFIX)/lib/
	ln -sf $(notdir $(SHARED)) $(DESTDIR)$(PREFIX)/lib/libdeform.so
	install -m 644 host/deform.h $(DESTDIR)$(PREFIX)/include/
	install -m 755 $(DEFORM) $(DESTDIR)$(PREFIX)/bin/
	sed -e 's|@PREFIX@|$(PREFIX)|' -e 's|@VERSION@|$(shell sed -n 's/^#define DF_VERSION_\(MAJOR\|MINOR\|PATCH\) //p' host/deform.h | paste -sd.)|' \
	  .ci/libdeform.pc.in > $(DESTDIR)$(PREFIX)/lib/pkgconfig/libdeform.pc

# make fuzz: each libFuzzer target for FUZZ_SECONDS (default 60) from its
# seed corpus in tests/fuzz/ (and tests/fuzz/NAME.dict when there is one),
# leak checking on; crashes land in build/fuzz/crashes/ and become
# regression tests (tests/fuzz/regressions/, replayed by make test).
# FUZZ_RUNS=N runs N inputs per target instead (the documented campaign,
# docs/reliability.md); each run's last stats line goes to
# build/fuzz/NAME.stats.
FUZZ_SECONDS ?= 60
FUZZ_RUNS ?=
# FUZZ_TARGETS="tet body" runs only those (default: every tests/fuzz/fuzz_*.c).
FUZZ_TARGETS ?= $(patsubst tests/fuzz/fuzz_%.c,%,$(wildcard tests/fuzz/fuzz_*.c))
FUZZERS := $(patsubst %,build/fuzz/fuzz_%,$(FUZZ_TARGETS))
fuzz:
	@sh .ci/deps fuzz
	@$(MAKE) --no-print-directory config=fuzz build/fuzz/libdeform.a
	@$(MAKE) --no-print-directory config=fuzz $(FUZZERS) build/fuzz/make_seeds
	@mkdir -p build/fuzz/crashes build/fuzz/seeds/corpus_body build/fuzz/seeds/corpus_tet
	@build/fuzz/make_seeds build/fuzz/seeds
	@for f in $(FUZZERS); do \
	  name=$$(basename $$f | sed 's/^fuzz_//'); \
	  mkdir -p build/fuzz/corpus_$$name tests/fuzz/corpus_$$name; \
	  dict=""; [ -f tests/fuzz/$$name.dict ] && dict="-dict=tests/fuzz/$$name.dict"; \
	  seeds=""; [ -d build/fuzz/seeds/corpus_$$name ] && seeds="build/fuzz/seeds/corpus_$$name"; \
	  if [ -n "$(FUZZ_RUNS)" ]; then limit="-runs=$(FUZZ_RUNS)"; else limit="-max_total_time=$(FUZZ_SECONDS)"; fi; \
	  echo "== $$f ($$limit)"; \
	  $$f $$limit -max_len=65536 -timeout=10 -rss_limit_mb=2048 -detect_leaks=1 -print_final_stats=1 $$dict \
	    -artifact_prefix=build/fuzz/crashes/ build/fuzz/corpus_$$name tests/fuzz/corpus_$$name $$seeds \
	    2> build/fuzz/$$name.log || { tail -n 40 build/fuzz/$$name.log; exit 1; }; \
	  grep -E "^stat::|Done [0-9]+ runs" build/fuzz/$$name.log > build/fuzz/$$name.stats; \
	  cat build/fuzz/$$name.stats; \
	done

build/fuzz/make_seeds: tests/fuzz/make_seeds.c build/fuzz/libdeform.a
	clang $(CPPFLAGS) -std=c11 -O1 -g -fsanitize=address,undefined -o $@ $< build/fuzz/libdeform.a $(LIBS)

build/fuzz/fuzz_%: tests/fuzz/fuzz_%.c build/fuzz/libdeform.a
	clang $(CPPFLAGS) -std=c11 -O1 -g -fsanitize=address,undefined -fsanitize=fuzzer-no-link -c -o $@.o $<
	clang++ -O1 -g -fsanitize=address,undefined,fuzzer -o $@ $@.o build/fuzz/libdeform.a $(LIBS)

clean:
	rm -rf build out

-include $(shell find build/$(config)/obj -name '*.d' 2>/dev/null)
