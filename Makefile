# wtp - walk-through programming cell controller.
# `make` builds build/wtp; `make test` and `make run` install missing Debian
# packages first (scripts/install-deps.sh), so both work on a fresh machine.

BUILD    ?= build
CXX      ?= g++
CXXSTD   ?= -std=c++17
OPT      ?= -O2
WARN     := -Wall -Wextra -Werror
CPPFLAGS += -Iinclude -isystem /usr/include/eigen3 -DEIGEN_MPL2_ONLY
# Debug information is kept, zlib-compressed (-gz) in objects and binaries:
# about a third of the disk of plain -g; gdb, valgrind and the sanitizers read it.
DEBUG    ?= -g -gz
CXXFLAGS ?= $(OPT) $(DEBUG) $(WARN) $(CXXSTD) -MMD -MP
# SAN="-fsanitize=address,undefined" builds everything instrumented (make test-asan).
SAN      ?=
CXXFLAGS += $(SAN)
LDFLAGS  += $(SAN) -gz
LDLIBS   += -lcomedi -lyaml -lsocketcan -lpthread -lm
GTEST    := -lgtest -lgtest_main
# STATIC=1 links the firmware statically (boot image).
ifeq ($(STATIC),1)
LDFLAGS  += -static
endif

LIB_SRC  := $(shell find src -name '*.cpp' ! -path 'src/main/*' ! -path 'src/tools/*' | sort)
# The layers by folder (board/development.md, "Code layout"), one archive each,
# linked from the top down; `make check-layers` holds every file to its layer's
# rule: exec at the bottom, then the pure core, the ports and the simulated
# cell, the box, the commands.
EXEC_SRC := $(sort $(wildcard src/exec/*.cpp))
PORT_SRC := $(sort $(wildcard src/ports/*.cpp src/files/*.cpp))
SIM_SRC  := $(sort $(wildcard src/sim/*.cpp))
BOX_SRC  := $(sort $(wildcard src/box/*.cpp))
APP_SRC  := $(sort $(wildcard src/app/*.cpp))
CORE_SRC := $(filter-out $(EXEC_SRC) $(PORT_SRC) $(SIM_SRC) $(BOX_SRC) $(APP_SRC),$(LIB_SRC))
LIB_EXEC := $(BUILD)/libwtp_exec.a
LIB_CORE := $(BUILD)/libwtp_core.a
LIB_PORT := $(BUILD)/libwtp_ports.a
LIB_SIM  := $(BUILD)/libwtp_sim.a
LIB_BOX  := $(BUILD)/libwtp_box.a
LIB_APP  := $(BUILD)/libwtp_app.a
LIB      := $(LIB_APP) $(LIB_BOX) $(LIB_SIM) $(LIB_PORT) $(LIB_CORE) $(LIB_EXEC)
MAIN_SRC := $(wildcard src/main/*.cpp)
MAIN_OBJ := $(MAIN_SRC:%.cpp=$(BUILD)/obj/%.o)
TOOL_SRC := $(wildcard src/tools/*.cpp)
TOOLS    := $(TOOL_SRC:src/tools/%.cpp=$(BUILD)/%) $(BUILD)/c4g_sim $(BUILD)/fault_campaign $(BUILD)/can_record
UNIT_SRC := $(wildcard tests/unit/test_*.cpp)
UNIT_BIN := $(UNIT_SRC:tests/unit/%.cpp=$(BUILD)/tests/unit/%)
INT_SRC  := $(wildcard tests/integration/test_*.cpp)
INT_BIN  := $(INT_SRC:tests/integration/%.cpp=$(BUILD)/tests/integration/%)
TSUP_SRC := $(wildcard tests/support/*.cpp)
TSUP_OBJ := $(TSUP_SRC:%.cpp=$(BUILD)/obj/%.o)
BENCH_SRC:= $(wildcard tests/bench/bench_*.cpp)
BENCH_BIN:= $(BENCH_SRC:tests/bench/%.cpp=$(BUILD)/bench/%)

.PHONY: all deps test test-unit test-integration run bench clean image target-test fuzz fuzz-build test-asan rt-check check-config check-layers print-core-src
all: $(BUILD)/wtp $(TOOLS)

# Object files are kept between builds (they are intermediate in the pattern chains).
.SECONDARY:

deps:
	@bash scripts/install-deps.sh

$(BUILD)/obj/%.o: %.cpp
	@mkdir -p $(dir $@)
	$(CXX) $(CPPFLAGS) $(CXXFLAGS) -c $< -o $@

# A test may include a module's private header by its path from the root
# ("src/app/outputs.hpp"); the library's own files cannot.
$(BUILD)/obj/tests/%.o: CPPFLAGS += -I.

$(LIB_EXEC): $(EXEC_SRC:%.cpp=$(BUILD)/obj/%.o)
$(LIB_CORE): $(CORE_SRC:%.cpp=$(BUILD)/obj/%.o)
$(LIB_PORT): $(PORT_SRC:%.cpp=$(BUILD)/obj/%.o)
$(LIB_SIM): $(SIM_SRC:%.cpp=$(BUILD)/obj/%.o)
$(LIB_BOX): $(BOX_SRC:%.cpp=$(BUILD)/obj/%.o)
$(LIB_APP): $(APP_SRC:%.cpp=$(BUILD)/obj/%.o)
$(LIB_EXEC) $(LIB_CORE) $(LIB_PORT) $(LIB_SIM) $(LIB_BOX) $(LIB_APP):
	@mkdir -p $(dir $@)
	@rm -f $@
	ar rcs $@ $^

$(BUILD)/wtp: $(MAIN_OBJ) $(LIB)
	$(CXX) $(LDFLAGS) $(MAIN_OBJ) $(LIB) $(LDLIBS) -o $@

# The separate-process simulated C4G controller.
$(BUILD)/c4g_sim: $(BUILD)/obj/src/tools/c4g_sim_main.o $(LIB)
	$(CXX) $(LDFLAGS) $< $(LIB) $(LDLIBS) -o $@

# The fault campaign's command line: a test tool, linked with the test support code.
$(BUILD)/fault_campaign: $(BUILD)/obj/tests/tools/fault_campaign.o $(TSUP_OBJ) $(LIB)
	$(CXX) $(LDFLAGS) $< $(TSUP_OBJ) $(LIB) $(LDLIBS) -o $@

# The TPDO frames of box rig runs, as candump lines (tests/scripts/test_can_generic.py decodes them): a test tool.
$(BUILD)/can_record: $(BUILD)/obj/tests/tools/can_record.o $(TSUP_OBJ) $(LIB)
	$(CXX) $(LDFLAGS) $< $(TSUP_OBJ) $(LIB) $(LDLIBS) -o $@

# board/wtp.eds and board/wtp.dbc from the dictionary and its TPDO table (board/can.md).
.PHONY: can-files
can-files: $(BUILD)/wtp_eds
	$(BUILD)/wtp_eds --write board

# The closed-loop experiments of README "Stability observer": a test tool, linked with the test support code.
$(BUILD)/stability_map: $(BUILD)/obj/tests/tools/stability_map.o $(TSUP_OBJ) $(LIB)
	$(CXX) $(LDFLAGS) $< $(TSUP_OBJ) $(LIB) $(LDLIBS) -o $@

# The stability map (virtual mass x grip stiffness, observer off and on) and the
# damping experiment -> build/stability/ (csv, png, text); also run by `make run`.
.PHONY: stability
stability:
	@$(MAKE) --no-print-directory -j$$(nproc) $(BUILD)/stability_map
	@bash scripts/stability.sh $(BUILD)

$(BUILD)/%: $(BUILD)/obj/src/tools/%.o $(LIB)
	$(CXX) $(LDFLAGS) $< $(LIB) $(LDLIBS) -o $@

$(BUILD)/tests/unit/%: $(BUILD)/obj/tests/unit/%.o $(TSUP_OBJ) $(LIB)
	@mkdir -p $(dir $@)
	$(CXX) $(LDFLAGS) $< $(TSUP_OBJ) $(LIB) $(GTEST) $(LDLIBS) -o $@

$(BUILD)/tests/integration/%: $(BUILD)/obj/tests/integration/%.o $(TSUP_OBJ) $(LIB)
	@mkdir -p $(dir $@)
	$(CXX) $(LDFLAGS) $< $(TSUP_OBJ) $(LIB) $(GTEST) $(LDLIBS) -o $@

$(BUILD)/bench/%: $(BUILD)/obj/tests/bench/%.o $(LIB)
	@mkdir -p $(dir $@)
	$(CXX) $(LDFLAGS) $< $(LIB) -lbenchmark -lorocos-kdl $(LDLIBS) -o $@

tests-build: all $(UNIT_BIN) $(INT_BIN)

# Every unit and integration suite and the layer check; one summed "N passed, N failed" line.
test: deps
	@$(MAKE) --no-print-directory -j$$(nproc) tests-build
	@WTP_BIN=$(BUILD)/wtp WTP_C4G_SIM=$(BUILD)/c4g_sim WTP_LAYER_CHECK=1 bash scripts/run-tests.sh $(BUILD) $(UNIT_BIN) $(INT_BIN)

# The layers by folder (board/development.md, "Code layout"): a file that
# includes what its layer's rule does not allow fails.
check-layers:
	@bash scripts/check-layers.sh

print-core-src:
	@echo $(CORE_SRC)

test-unit: all $(UNIT_BIN)
	@bash scripts/run-tests.sh $(BUILD) $(UNIT_BIN)

# The main job: the paper's experiments on the simulated cell, logs + plots in build/run/.
run: deps
	@$(MAKE) --no-print-directory -j$$(nproc) all
	@bash scripts/run-experiments.sh $(BUILD)

# Benchmarks (board/cli.md): Google Benchmark binaries, `wtp sim` real-time
# factor, callgrind instructions per major frame -> build/bench/results.json + a table.
bench: deps
	@$(MAKE) --no-print-directory -j$$(nproc) all $(BENCH_BIN)
	@bash scripts/run-bench.sh $(BUILD)

# Wake-up latency of the box on the sim board (SCHED_FIFO 80, CPU 1, 100 us) vs
# cyclictest with the same settings, 5 interleaved rounds, 30 s each tool.
rt-check: deps
	@$(MAKE) --no-print-directory -j$$(nproc) $(BUILD)/exec_latency
	@bash scripts/rt-check.sh $(BUILD) 30 80 1 5

# The whole unit + integration suite under AddressSanitizer and UBSan
# (left out: the allocation-counting suites test_zero_alloc and test_kin_alloc,
# which interpose malloc, and test_instruction_budget, which runs callgrind on the -O2 build);
# the command-line tests run the sanitized build/asan/wtp and c4g_sim.
# g++ 12 at -O1 with ASan reports a false maybe-uninitialized inside libstdc++'s
# <regex>; that one warning is not an error here.
ASAN_BUILD := $(BUILD)/asan
ASAN_LEFT_OUT := %/test_zero_alloc %/test_kin_alloc %/test_instruction_budget
test-asan: deps
	@$(MAKE) --no-print-directory -j$$(nproc) BUILD=$(ASAN_BUILD) OPT=-O1 \
	  WARN="$(WARN) -Wno-maybe-uninitialized" \
	  SAN="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined" tests-build
	@ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	  WTP_BIN=$(ASAN_BUILD)/wtp WTP_C4G_SIM=$(ASAN_BUILD)/c4g_sim bash scripts/run-tests.sh $(ASAN_BUILD) $(filter-out $(ASAN_LEFT_OUT),$(UNIT_BIN:$(BUILD)/%=$(ASAN_BUILD)/%) $(INT_BIN:$(BUILD)/%=$(ASAN_BUILD)/%))

# libFuzzer targets tests/fuzz/fuzz_*.cpp (clang++-14, ASan + UBSan), built with the library
# sources into build/fuzz/ and run FUZZ_SECONDS each on tests/fuzz/corpus/<target>/; exits
# non-zero on a crash (scripts/fuzz.sh). The library is instrumented for coverage.
FUZZ_CXX     ?= clang++-14
FUZZ_SECONDS ?= 60
FUZZ_BUILD   := $(BUILD)/fuzz
FUZZ_SAN     := -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer
FUZZ_FLAGS   := -std=c++17 -O1 -g -Wall -Wextra $(FUZZ_SAN) -MMD -MP
FUZZ_SRC     := $(wildcard tests/fuzz/fuzz_*.cpp)
FUZZ_BIN     := $(FUZZ_SRC:tests/fuzz/%.cpp=$(FUZZ_BUILD)/%)
FUZZ_LIB_OBJ := $(LIB_SRC:%.cpp=$(FUZZ_BUILD)/obj/%.o)
FUZZ_LIB     := $(FUZZ_BUILD)/libwtp_fuzz.a

$(FUZZ_BUILD)/obj/%.o: %.cpp
	@mkdir -p $(dir $@)
	$(FUZZ_CXX) $(CPPFLAGS) $(FUZZ_FLAGS) -fsanitize=fuzzer-no-link -c $< -o $@

$(FUZZ_LIB): $(FUZZ_LIB_OBJ)
	@rm -f $@
	ar rcs $@ $^

$(FUZZ_BUILD)/fuzz_%: $(FUZZ_BUILD)/obj/tests/fuzz/fuzz_%.o $(FUZZ_LIB)
	$(FUZZ_CXX) $(FUZZ_SAN) -fsanitize=fuzzer $< $(FUZZ_LIB) -lyaml -lcomedi -lsocketcan -lpthread -lm -o $@

# Seed generator of the binary corpora (scripts/fuzz.sh seeds).
$(FUZZ_BUILD)/seedgen: $(FUZZ_BUILD)/obj/tests/fuzz/seedgen.o $(FUZZ_LIB)
	$(FUZZ_CXX) $(FUZZ_SAN) -fsanitize=fuzzer-no-link $< $(FUZZ_LIB) -lyaml -lcomedi -lsocketcan -lpthread -lm -o $@

fuzz-build: $(FUZZ_BIN) $(FUZZ_BUILD)/seedgen

fuzz:
	@bash scripts/install-deps.sh fuzz
	@$(MAKE) --no-print-directory fuzz-build
	@FUZZ_SECONDS=$(FUZZ_SECONDS) bash scripts/fuzz.sh $(FUZZ_BUILD) $(FUZZ_BIN)

# Statically linked firmware for the boot image.
STATIC_BUILD := $(BUILD)/static
static: deps
	@$(MAKE) --no-print-directory -j$$(nproc) BUILD=$(STATIC_BUILD) STATIC=1 $(STATIC_BUILD)/wtp $(STATIC_BUILD)/c4g_sim

image: static
	@bash scripts/install-deps.sh image
	@bash scripts/build-image.sh $(BUILD)

target-test: image
	@bash scripts/target-test.sh $(BUILD)

check-config: all
	$(BUILD)/wtp check --config config/cell.yaml

clean:
	rm -rf $(BUILD)

-include $(shell find $(BUILD)/obj -name '*.d' 2>/dev/null)
-include $(shell find $(FUZZ_BUILD)/obj -name '*.d' 2>/dev/null)
