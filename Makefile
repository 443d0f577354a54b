# rayfarm - one honest Makefile.
#
#   make            bin/rayfarm, bin/rayfarm-master, bin/rayfarm-worker
#   make deps       install the Debian packages needed (as root, apt-get)
#   make demo       render scenes/seed.json with a local farm -> out/seed.png
#   make test       unit + integration tests, then again under ASan/UBSan
#   make check      the tests once, in this build (no sanitizer pass)
#   make bench      benchmarks (timings are printed, never asserted)
#
# Variables: BUILD (object dir), BIN (binary dir), SAN=1 (sanitizers),
# OPT (optimisation flags).

BUILD ?= build
BIN ?= bin
CC ?= cc
OPT ?= -O2
SAN ?=

CFLAGS_BASE := -std=c11 -Wall -Wextra -Wpedantic -Werror -g -ffp-contract=off \
               -D_POSIX_C_SOURCE=200809L -Icommon -I/usr/include/cjson
ifeq ($(SAN),1)
  SANFLAGS := -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer
  OPT := -O1
endif
CFLAGS += $(CFLAGS_BASE) $(OPT) $(SANFLAGS) -MMD -MP
LDFLAGS += $(SANFLAGS)
LDLIBS := -lzmq -lsodium -lpng -lcjson -lpthread -lm

COMMON_SRC := $(wildcard common/*.c)
COMMON_OBJ := $(COMMON_SRC:%.c=$(BUILD)/%.o)
LIB := $(BUILD)/librayfarm.a

CLI_SRC := $(wildcard cli/*.c)
MASTER_SRC := $(wildcard master/*.c)
WORKER_SRC := $(wildcard worker/*.c)

PROGS := $(BIN)/rayfarm
ifneq ($(MASTER_SRC),)
  PROGS += $(BIN)/rayfarm-master
endif
ifneq ($(WORKER_SRC),)
  PROGS += $(BIN)/rayfarm-worker
endif

TEST_SRC := $(wildcard tests/test_*.c)
TEST_BIN := $(TEST_SRC:tests/%.c=$(BUILD)/tests/%)
TEST_SUPPORT := $(wildcard tests/support/*.c)
TEST_SUPPORT_OBJ := $(TEST_SUPPORT:%.c=$(BUILD)/%.o)

.PHONY: all deps demo test check bench clean
all: $(PROGS)

$(BUILD)/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -c $< -o $@

$(LIB): $(COMMON_OBJ)
	@mkdir -p $(dir $@)
	$(AR) rcs $@ $^

$(BIN)/rayfarm: $(CLI_SRC:%.c=$(BUILD)/%.o) $(LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS) $^ $(LDLIBS) -o $@

$(BIN)/rayfarm-master: $(MASTER_SRC:%.c=$(BUILD)/%.o) $(LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS) $^ $(LDLIBS) -o $@

$(BIN)/rayfarm-worker: $(WORKER_SRC:%.c=$(BUILD)/%.o) $(LIB)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS) $^ $(LDLIBS) -o $@

$(BUILD)/tests/%: $(BUILD)/tests/%.o $(TEST_SUPPORT_OBJ) $(LIB)
	$(CC) $(LDFLAGS) $^ $(LDLIBS) -lcmocka -o $@

# Debian packages: build (zmq, png, cjson, sodium), tests (cmocka),
# tools the tests and benchmarks call (valgrind, gnuplot, iproute2).
DEB_PKGS := libzmq3-dev libsodium-dev libpng-dev libcjson-dev libcmocka-dev \
            valgrind iproute2
deps:
	apt-get update -qq
	DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $(DEB_PKGS)

DEMO_FLAGS ?= --workers 2 --aa whitted --stats-json out/seed-stats.json
demo: all
	@mkdir -p out
	$(BIN)/rayfarm render scenes/seed.json -o out/seed.png $(DEMO_FLAGS)

check: all $(TEST_BIN)
	RAYFARM_BIN=$(BIN) sh tests/run.sh $(TEST_BIN)

test: check
	$(MAKE) --no-print-directory SAN=1 BUILD=$(BUILD)/asan BIN=$(BUILD)/asan/bin check

bench: all
	sh tests/bench.sh $(BIN)

clean:
	rm -rf $(BUILD) $(BIN) out

-include $(COMMON_OBJ:.o=.d) $(wildcard $(BUILD)/cli/*.d $(BUILD)/master/*.d $(BUILD)/worker/*.d $(BUILD)/tests/*.d $(BUILD)/tests/support/*.d)
