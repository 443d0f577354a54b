# rayfarm - one honest Makefile.
#
#   make            bin/rayfarm, bin/rayfarm-master, bin/rayfarm-worker,
#                   bin/rayfarm-encode (with FFmpeg), bin/rayfarm-web (with
#                   libmicrohttpd)
#   make deps       install the Debian packages needed (as root, apt-get)
#   make demo       render scenes/seed.json with a local farm -> out/seed.png
#   make test       unit + integration tests, then again under ASan/UBSan
#   make check      the layer check, then the tests once, in this build (no sanitizer pass)
#   make bench      benchmarks (timings are printed, never asserted)
#   make bench-deps POV-Ray and gnuplot, the peers and plots of the benchmarks
#
# Variables: BUILD (object dir), BIN (binary dir), SAN=1 (sanitizers),
# OPT (optimisation flags), SIMD=none (the BVH's box tests in plain C
# instead of SSE2: the same images and counters), HAVE_EMBREE= (without
# Embree), HAVE_OPENEXR= (without OpenEXR), HAVE_FFMPEG= (without FFmpeg:
# no `rayfarm encode`), HAVE_MHD= (without rayfarm-web), PKG_CONFIG. A build with other
# SAN or SIMD wants its own BUILD and BIN (make does not rebuild objects
# when flags change).
# CFLAGS, CPPFLAGS, LDFLAGS and LDLIBS are the user's: they are added to the
# required flags below and never replace them (`make CFLAGS=-O0` still
# builds with -std=c11 -Werror -ffp-contract=off ...).

BUILD ?= build
BIN ?= bin
CC ?= cc
OPT ?= -O3
SAN ?=
SIMD ?=
PKG_CONFIG ?= pkg-config

# ---- flags ---------------------------------------------------------------
#
# The compile line is: required flags (RF_CPPFLAGS, RF_CFLAGS), OPT and the
# sanitizers, the user's CPPFLAGS and CFLAGS (so they can add warnings,
# -O0, -march=...), then RF_FPFLAGS last of all. -ffp-contract=off must
# come after anything the user gives: -ffp-contract=fast, or -std=gnu11
# (GCC contracts by default outside ISO C modes), would fuse a * b + c into
# one rounding and move pixels between machines. The -ffast-math family
# changes results in ways no later flag undoes, so it is refused here.
RF_CPPFLAGS := -D_POSIX_C_SOURCE=200809L -Icommon
RF_CFLAGS := -std=c11 -Wall -Wextra -Wpedantic -Werror -g
RF_FPFLAGS := -ffp-contract=off
RF_UNSAFE_MATH := -ffast-math -Ofast -funsafe-math-optimizations -fassociative-math \
                  -freciprocal-math -ffinite-math-only -fno-signed-zeros
ifneq ($(filter $(RF_UNSAFE_MATH),$(CFLAGS) $(CPPFLAGS) $(OPT) $(LDFLAGS)),)
  $(error $(filter $(RF_UNSAFE_MATH),$(CFLAGS) $(CPPFLAGS) $(OPT) $(LDFLAGS)): images must be bit-identical on every machine; build without it)
endif
ifeq ($(SAN),1)
  SANFLAGS := -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer
  OPT := -O1
endif
ifeq ($(SIMD),none)
  RF_CPPFLAGS += -DRF_SIMD_NONE
else ifneq ($(SIMD),)
  $(error SIMD=$(SIMD): expected SIMD=none (plain C box tests) or no SIMD (SSE2 where the target has it))
endif

# ---- libraries -------------------------------------------------------------
#
# From pkg-config: Debian ships a .pc file for each of these. Without
# pkg-config, or without a package's .pc (a fresh machine before `make
# deps`), the second argument is used: Debian's flags.
pkg_cflags = $(shell $(PKG_CONFIG) --cflags $(1) 2>/dev/null || echo '$(2)')
pkg_libs = $(shell $(PKG_CONFIG) --libs $(1) 2>/dev/null || echo '$(2)')
RF_CPPFLAGS += $(call pkg_cflags,libzmq libsodium libpng libcjson,-I/usr/include/cjson)
RF_LIBS := $(call pkg_libs,libzmq libsodium libpng libcjson,-lzmq -lsodium -lpng -lcjson) -lpthread -lm
TEST_CFLAGS := $(call pkg_cflags,cmocka,)
TEST_LIBS := $(call pkg_libs,cmocka,-lcmocka)
YAML_CFLAGS := $(call pkg_cflags,yaml-0.1,)
YAML_LIBS := $(call pkg_libs,yaml-0.1,-lyaml)
# Optional Embree 3 backend (--accel embree, rayfarm bench rays): used when
# libembree-dev is installed (it has no .pc file: the header tells);
# HAVE_EMBREE= builds without it.
HAVE_EMBREE ?= $(shell test -f /usr/include/embree3/rtcore.h && echo 1)
ifeq ($(HAVE_EMBREE),1)
  RF_CPPFLAGS += -DRF_HAVE_EMBREE
  RF_LIBS += -lembree3
endif
# Optional OpenEXR output (-o FRAME.exr) through the OpenEXR C library
# (OpenEXRCore): used when libopenexr-dev is installed (the header tells:
# its OpenEXR.pc lists the C++ libraries, OpenEXR, Iex, IlmThread, Imath,
# and the code includes <OpenEXR/openexr.h> and links only the C one);
# HAVE_OPENEXR= builds without it.
HAVE_OPENEXR ?= $(shell test -f /usr/include/OpenEXR/openexr.h && echo 1)
ifeq ($(HAVE_OPENEXR),1)
  RF_CPPFLAGS += -DRF_HAVE_OPENEXR
  RF_LIBS += -lOpenEXRCore
endif

# Optional video output (`rayfarm encode`: MP4, animated GIF and WebP)
# through FFmpeg's libraries (libavcodec-dev libavformat-dev
# libavfilter-dev libswscale-dev libavutil-dev): used when pkg-config finds
# all five; HAVE_FFMPEG= builds without them. Only bin/rayfarm-encode, the
# program `rayfarm encode` runs (encode/), and the test of the encoder link
# them (FFMPEG_LIBS): bin/rayfarm does not, so that no other command loads
# and relocates their hundred-odd shared objects at start-up, and the
# master, the worker and the render nodes that run them never need FFmpeg.
FFMPEG_PC := libavformat libavcodec libavfilter libswscale libavutil
HAVE_FFMPEG ?= $(shell $(PKG_CONFIG) --exists $(FFMPEG_PC) 2>/dev/null && echo 1)
FFMPEG_LIBS :=
ifeq ($(HAVE_FFMPEG),1)
  RF_CPPFLAGS += -DRF_HAVE_FFMPEG $(call pkg_cflags,$(FFMPEG_PC),)
  FFMPEG_LIBS := $(call pkg_libs,$(FFMPEG_PC),-lavformat -lavcodec -lavfilter -lswscale -lavutil)
endif

# Optional web dashboard rayfarm-web (web/, docs/http-api.md) through
# libmicrohttpd: built when libmicrohttpd-dev is installed (the header
# tells); HAVE_MHD= builds without it. Only rayfarm-web links it: a render
# node needs nothing more than before.
HAVE_MHD ?= $(shell test -f /usr/include/microhttpd.h && echo 1)
MHD_CFLAGS := $(call pkg_cflags,libmicrohttpd,)
MHD_LIBS := $(call pkg_libs,libmicrohttpd,-lmicrohttpd)

ALL_CFLAGS = $(RF_CPPFLAGS) $(CPPFLAGS) $(RF_CFLAGS) $(OPT) $(SANFLAGS) $(CFLAGS) -MMD -MP $(RF_FPFLAGS)
ALL_LDFLAGS = $(SANFLAGS) $(LDFLAGS)
ALL_LDLIBS = $(RF_LIBS) $(LDLIBS)

LAYERS := base scene load accel render farm
COMMON_SRC := $(foreach l,$(LAYERS),$(wildcard common/$(l)/*.c))
COMMON_OBJ := $(COMMON_SRC:%.c=$(BUILD)/%.o)
LIB := $(BUILD)/librayfarm.a

CLI_SRC := $(wildcard cli/*.c)
MASTER_SRC := $(wildcard master/*.c)
WORKER_SRC := $(wildcard worker/*.c)
ENCODE_SRC := $(wildcard encode/*.c)
# rayfarm encode's command line, read by bin/rayfarm and bin/rayfarm-encode
ENCODE_ARGS_OBJ := $(BUILD)/cli/encode_args.o
WEB_SRC := $(wildcard web/*.c)
PAGE_FILES := $(sort $(wildcard web/page/*))

PROGS := $(BIN)/rayfarm
ifneq ($(MASTER_SRC),)
  PROGS += $(BIN)/rayfarm-master
endif
ifneq ($(WORKER_SRC),)
  PROGS += $(BIN)/rayfarm-worker
endif
ifeq ($(HAVE_FFMPEG)$(if $(ENCODE_SRC),y),1y)
  PROGS += $(BIN)/rayfarm-encode
endif
ifeq ($(HAVE_MHD)$(if $(WEB_SRC),y),1y)
  PROGS += $(BIN)/rayfarm-web
endif

TEST_SRC := $(wildcard tests/test_*.c)
TEST_BIN := $(TEST_SRC:tests/%.c=$(BUILD)/tests/%)
TEST_SUPPORT := $(wildcard tests/support/*.c)
TEST_SUPPORT_OBJ := $(TEST_SUPPORT:%.c=$(BUILD)/%.o)

.PHONY: all deps bench-deps demo test check layers bench clean
all: $(PROGS)

$(BUILD)/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC) $(ALL_CFLAGS) -c $< -o $@

$(LIB): $(COMMON_OBJ)
	@mkdir -p $(dir $@)
	$(AR) rcs $@ $^

$(BIN)/rayfarm: $(CLI_SRC:%.c=$(BUILD)/%.o) $(LIB)
	@mkdir -p $(dir $@)
	$(CC) $(ALL_LDFLAGS) $^ $(ALL_LDLIBS) -o $@

# rayfarm-encode: encode/*.c with rayfarm's parser of the encode command
# line (cli/encode_args.c) and FFmpeg
$(BUILD)/encode/%.o: RF_CPPFLAGS += -Icli
$(BIN)/rayfarm-encode: $(ENCODE_SRC:%.c=$(BUILD)/%.o) $(ENCODE_ARGS_OBJ) $(LIB)
	@mkdir -p $(dir $@)
	$(CC) $(ALL_LDFLAGS) $^ $(FFMPEG_LIBS) $(ALL_LDLIBS) -o $@

$(BIN)/rayfarm-master: $(MASTER_SRC:%.c=$(BUILD)/%.o) $(LIB)
	@mkdir -p $(dir $@)
	$(CC) $(ALL_LDFLAGS) $^ $(ALL_LDLIBS) -o $@

$(BIN)/rayfarm-worker: $(WORKER_SRC:%.c=$(BUILD)/%.o) $(LIB)
	@mkdir -p $(dir $@)
	$(CC) $(ALL_LDFLAGS) $^ $(ALL_LDLIBS) -o $@

# rayfarm-web: web/*.c, and its page (web/page/*) compiled in as a table
# (scripts/embed-page.sh -> $(BUILD)/web/page_data.c, web/page.h)
$(BUILD)/web/%.o: RF_CPPFLAGS += $(MHD_CFLAGS)
$(BUILD)/web/page_data.c: $(PAGE_FILES) scripts/embed-page.sh
	@mkdir -p $(dir $@)
	sh scripts/embed-page.sh $@ $(PAGE_FILES)
$(BUILD)/web/page_data.o: $(BUILD)/web/page_data.c
	$(CC) $(ALL_CFLAGS) -Iweb -c $< -o $@
$(BIN)/rayfarm-web: $(WEB_SRC:%.c=$(BUILD)/%.o) $(BUILD)/web/page_data.o $(LIB)
	@mkdir -p $(dir $@)
	$(CC) $(ALL_LDFLAGS) $^ $(MHD_LIBS) $(ALL_LDLIBS) -o $@

# test objects are kept (not deleted as intermediates) so that a second make
# rebuilds nothing
.SECONDARY: $(TEST_BIN:%=%.o) $(TEST_SUPPORT_OBJ)
$(BUILD)/tests/%: $(BUILD)/tests/%.o $(TEST_SUPPORT_OBJ) $(LIB)
	$(CC) $(ALL_LDFLAGS) $^ $(TEST_LIBS) $(ALL_LDLIBS) -o $@

# tests compile with cmocka's flags; the deploy-files test parses YAML
# (docker/compose.yaml, docker/k8s/)
$(BUILD)/tests/%.o: RF_CPPFLAGS += $(TEST_CFLAGS) $(YAML_CFLAGS)
$(BUILD)/tests/test_deploy_files: TEST_LIBS += $(YAML_LIBS)
# the encoder's tests link FFmpeg (render/video.c)
$(BUILD)/tests/test_encode: TEST_LIBS += $(FFMPEG_LIBS)
# the scheduler's unit tests link the master's scheduler module
$(BUILD)/tests/test_sched: $(BUILD)/master/sched.o
# and the events tests the master's event ring
$(BUILD)/tests/test_events: $(BUILD)/master/events.o
# the web server's tests link its modules that need no libmicrohttpd
$(BUILD)/tests/test_web: $(BUILD)/web/thumb.o $(BUILD)/web/ring.o $(BUILD)/web/text.o

# ---- version: `PROG --version` and the worker's HELLO (common/farm/version.h)
# VERSION is debian/changelog's; GIT_REV the tree's git revision (with
# "-dirty" while tracked files have uncommitted changes); where there is no
# git tree, give it: make GIT_REV=0123456789ab. version.o is rebuilt when
# either changes (the stamp file holds both).
VERSION := $(shell sed -n '1s/^[^(]*(\([^)]*\)).*/\1/p' debian/changelog 2>/dev/null)
GIT_REV ?= $(shell r=$$(git rev-parse --short=12 HEAD 2>/dev/null) && { git diff --quiet HEAD 2>/dev/null || r=$$r-dirty; } && echo $$r)
GIT_REV := $(GIT_REV)
VERSION_STAMP := $(BUILD)/version.stamp
$(BUILD)/common/farm/version.o: CFLAGS += -DRF_VERSION='"$(or $(VERSION),unknown)"' \
                                          -DRF_GIT_REV='"$(or $(GIT_REV),unknown)"'
$(BUILD)/common/farm/version.o: $(VERSION_STAMP)
$(VERSION_STAMP): FORCE
	@mkdir -p $(dir $@)
	@echo '$(VERSION) $(GIT_REV)' | cmp -s - $@ 2>/dev/null || echo '$(VERSION) $(GIT_REV)' > $@
.PHONY: FORCE

# Debian packages: build (zmq, png, cjson, sodium, pkg-config; openexr and
# FFmpeg, microhttpd, optional but tested), tests (cmocka, yaml), tools the tests and
# benchmarks call (valgrind, gnuplot, iproute2; curl and openssl: rayfarm-web's TLS
# test; nftables and python3: the network test's packet loss and delay proxy).
FFMPEG_PKGS := libavcodec-dev libavformat-dev libavfilter-dev libswscale-dev libavutil-dev
DEB_PKGS := libzmq3-dev libsodium-dev libpng-dev libcjson-dev libopenexr-dev $(FFMPEG_PKGS) \
            libmicrohttpd-dev libcmocka-dev libyaml-dev pkg-config valgrind iproute2 curl openssl \
            nftables python3
# The deployment tests' tools (DEPLOY_TESTS below): podman and what it
# needs here (runc; netavark and aardvark-dns for compose's service names;
# catatonit for the pods of kube play),
# podman-compose, debootstrap for the base image, Slurm and munge, and
# Debian's packaging tools.
DEPLOY_PKGS := podman runc netavark aardvark-dns catatonit podman-compose debootstrap iptables \
               slurm-wlm munge dpkg-dev debhelper lintian
# The browser test's (tests/browser.sh): headless Chromium, its WebDriver
# and Selenium for Debian's python3.
BROWSER_PKGS := chromium chromium-driver python3-selenium
deps:
	apt-get update -qq
	DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $(DEB_PKGS) \
	    $(DEPLOY_PKGS) $(BROWSER_PKGS)

# ---- install: make install [PREFIX=/usr/local] [DESTDIR=STAGING] -----------
# The programs (rayfarm-encode with FFmpeg, rayfarm-web with
# libmicrohttpd), their man pages, the systemd units (ExecStart pointed
# at BINDIR), the example environment file and the example scenes; the
# exact list is in docs/deploy.md ("make install") and tests/install.sh
# checks it. debian/rules installs with PREFIX=/usr and Debian's unit dir.
PREFIX ?= /usr/local
BINDIR ?= $(PREFIX)/bin
MANDIR ?= $(PREFIX)/share/man
DATADIR ?= $(PREFIX)/share/rayfarm
UNITDIR ?= $(PREFIX)/lib/systemd/system
MAN_PAGES := docs/man/rayfarm.1 docs/man/rayfarm-master.1 docs/man/rayfarm-worker.1
ifneq ($(filter $(BIN)/rayfarm-web,$(PROGS)),)
  MAN_PAGES += docs/man/rayfarm-web.1
endif
ifneq ($(filter $(BIN)/rayfarm-encode,$(PROGS)),)
  MAN_PAGES += docs/man/rayfarm-encode.1
endif
UNITS := scripts/systemd/rayfarm-master.service scripts/systemd/rayfarm-worker.service
SCENE_FILES := $(filter-out %.py,$(wildcard scenes/*.* scenes/assets/*.*))
.PHONY: install uninstall
install: all
	install -d $(DESTDIR)$(BINDIR) $(DESTDIR)$(MANDIR)/man1 $(DESTDIR)$(UNITDIR) \
	    $(DESTDIR)$(DATADIR)/scenes/assets
	install -m 755 $(PROGS) $(DESTDIR)$(BINDIR)/
	for f in $(MAN_PAGES); do \
	    sed '/^\.TH/s/"rayfarm [^"]*"/"rayfarm $(VERSION)"/' $$f > $(DESTDIR)$(MANDIR)/man1/$${f##*/} && \
	    chmod 644 $(DESTDIR)$(MANDIR)/man1/$${f##*/} || exit 1; \
	done
	for f in $(UNITS); do \
	    sed 's|/usr/local/bin/|$(BINDIR)/|g' $$f > $(DESTDIR)$(UNITDIR)/$${f##*/} && \
	    chmod 644 $(DESTDIR)$(UNITDIR)/$${f##*/} || exit 1; \
	done
	install -m 644 scripts/systemd/rayfarm.env.example $(DESTDIR)$(DATADIR)/
	install -m 644 $(filter-out scenes/assets/%,$(SCENE_FILES)) $(DESTDIR)$(DATADIR)/scenes/
	install -m 644 $(filter scenes/assets/%,$(SCENE_FILES)) $(DESTDIR)$(DATADIR)/scenes/assets/

uninstall:
	rm -f $(addprefix $(DESTDIR)$(BINDIR)/,$(notdir $(PROGS))) \
	    $(addprefix $(DESTDIR)$(MANDIR)/man1/,$(notdir $(MAN_PAGES))) \
	    $(addprefix $(DESTDIR)$(UNITDIR)/,$(notdir $(UNITS)))
	rm -rf $(DESTDIR)$(DATADIR)

DEMO_FLAGS ?= --workers 2 --aa whitted --stats-json out/seed-stats.json
# Optional, for `make bench` and `rayfarm bench accuracy`: the peers and plots.
bench-deps:
	apt-get update -qq
	DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends povray gnuplot-nox

demo: all
	@mkdir -p out
	$(BIN)/rayfarm render scenes/seed.json -o out/seed.png $(DEMO_FLAGS)

# common/ is used one way only: base < scene < load, accel < render < farm
# (docs/layers.md); an upward include fails the check before any test runs.
layers:
	sh scripts/check-layers.sh

# Deployment tests, shell scripts run by tests/run.sh like the test
# programs (exit 77: skipped, where their tools are missing): make install,
# a Slurm cluster, the container image with compose and kube play, the
# Debian package. They test the shipped build, so they run in the plain
# pass only, not again in the sanitizer pass of `make test`;
# DEPLOY_TESTS= leaves them out of `make check`.
DEPLOY_TESTS ?= tests/install.sh tests/slurm.sh tests/containers.sh tests/package.sh
ifeq ($(SAN),1)
  override DEPLOY_TESTS :=
endif

# The dashboard in a real browser (tests/browser.sh: headless Chromium
# through Selenium against a master, two workers and rayfarm-web; exit 77
# where any of them is missing). It runs in both passes of `make test`, so
# the second drives the sanitizer build of rayfarm-web; BROWSER_TESTS=
# leaves it out.
BROWSER_TESTS ?= tests/browser.sh

check: layers all $(TEST_BIN)
	RAYFARM_BIN=$(BIN) sh tests/run.sh $(TEST_BIN) $(BROWSER_TESTS) $(DEPLOY_TESTS)

test: check
	$(MAKE) --no-print-directory SAN=1 BUILD=$(BUILD)/asan BIN=$(BUILD)/asan/bin check

bench: all
	sh tests/bench.sh $(BIN)
	sh tests/bench_web.sh $(BIN)

clean:
	rm -rf $(BUILD) $(BIN) out

-include $(COMMON_OBJ:.o=.d) $(wildcard $(BUILD)/cli/*.d $(BUILD)/master/*.d $(BUILD)/worker/*.d $(BUILD)/encode/*.d $(BUILD)/web/*.d $(BUILD)/tests/*.d $(BUILD)/tests/support/*.d)

# ---- fuzz: libFuzzer targets (tests/fuzz/, docs/fuzzing.md) -----------------
#
#   make fuzz FUZZ_SECONDS=N   build each tests/fuzz/fuzz_*.c with clang
#                              (-fsanitize=fuzzer,address,undefined) into
#                              $(BUILD)/fuzz/ and run it N seconds on its
#                              seed corpus tests/corpus/<target>/; new inputs
#                              go to $(BUILD)/fuzz/corpus/<target>/, crashes
#                              to $(BUILD)/fuzz/crashes/<target>/.
#   make fuzz-build            only build the targets.
# FUZZ_TARGETS=fuzz_nff picks targets; FUZZ_ARGS adds libFuzzer options.

FUZZ_CC ?= clang
FUZZ_SECONDS ?= 60
FUZZ_ARGS ?=
FUZZ_DIR := $(BUILD)/fuzz
FUZZ_SAN := -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer
FUZZ_CFLAGS := $(RF_CPPFLAGS) $(RF_CFLAGS) -O1 -fsanitize=fuzzer-no-link $(FUZZ_SAN) -MMD -MP \
               $(RF_FPFLAGS)
FUZZ_TARGETS ?= $(filter-out fuzz_common,$(patsubst tests/fuzz/%.c,%,$(wildcard tests/fuzz/fuzz_*.c)))
FUZZ_BINS := $(FUZZ_TARGETS:%=$(FUZZ_DIR)/%)
FUZZ_LIB_OBJ := $(COMMON_SRC:%.c=$(FUZZ_DIR)/obj/%.o)

.PHONY: fuzz fuzz-build
fuzz-build: $(FUZZ_BINS)
.SECONDARY: $(FUZZ_TARGETS:%=$(FUZZ_DIR)/obj/tests/fuzz/%.o) $(FUZZ_DIR)/obj/tests/fuzz/fuzz_common.o

$(FUZZ_DIR)/obj/%.o: %.c
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -c $< -o $@

$(FUZZ_DIR)/librayfarm.a: $(FUZZ_LIB_OBJ)
	$(AR) rcs $@ $^

$(FUZZ_DIR)/fuzz_%: $(FUZZ_DIR)/obj/tests/fuzz/fuzz_%.o $(FUZZ_DIR)/obj/tests/fuzz/fuzz_common.o \
                    $(FUZZ_DIR)/librayfarm.a
	$(FUZZ_CC) -fsanitize=fuzzer $(FUZZ_SAN) $^ $(ALL_LDLIBS) -o $@

fuzz: $(FUZZ_BINS)
	@failed=""; for t in $(FUZZ_TARGETS); do \
	    mkdir -p $(FUZZ_DIR)/corpus/$$t $(FUZZ_DIR)/crashes/$$t tests/corpus/$$t; \
	    dict=""; [ -f tests/fuzz/$$t.dict ] && dict="-dict=tests/fuzz/$$t.dict"; \
	    echo "== $$t: $(FUZZ_SECONDS) s"; \
	    $(FUZZ_DIR)/$$t -max_total_time=$(FUZZ_SECONDS) -timeout=20 -rss_limit_mb=2048 \
	        -print_final_stats=1 $$dict -artifact_prefix=$(FUZZ_DIR)/crashes/$$t/ $(FUZZ_ARGS) \
	        $(FUZZ_DIR)/corpus/$$t tests/corpus/$$t || failed="$$failed $$t"; \
	done; \
	if [ -n "$$failed" ]; then echo "fuzz: crashes in:$$failed (see $(FUZZ_DIR)/crashes/)"; exit 1; fi; \
	echo "fuzz: no crashes"

-include $(wildcard $(FUZZ_DIR)/obj/common/*/*.d $(FUZZ_DIR)/obj/tests/fuzz/*.d)

# ---- valgrind: the farm's integration tests under valgrind ------------------
#
#   make valgrind   runs tests/test_farm (and the short soak) with
#                   RAYFARM_VALGRIND=1: every rayfarm-master and
#                   rayfarm-worker the tests start runs under
#                   `valgrind --error-exitcode=99 --leak-check=full`; a
#                   memory error or a definite leak fails the test (a clean
#                   stop must exit 0, and any valgrind report in a child's
#                   log fails it too). Normal build, no sanitizers.
# VALGRIND_TESTS picks the test programs.

VALGRIND_TESTS ?= $(BUILD)/tests/test_farm
.PHONY: valgrind
valgrind: all $(VALGRIND_TESTS)
	RAYFARM_VALGRIND=1 RAYFARM_BIN=$(BIN) sh tests/run.sh $(VALGRIND_TESTS)
