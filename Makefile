# The AUV control system: one hand-written Makefile for everything.
#
# Public targets (each installs what is missing first, through script/deps):
#   make            build everything into build/ (executables in build/bin/)
#   make test       build, then run every test (C unit tests, pytest suites) and print the totals
#   make run        the simulated mission, end to end
#   make bench-lcm  LCM round-trip latency on this machine (the floor for later latency figures)
#   make spy        lcm-spy with every project channel decoded
#   make topside    the topside console (a web page) on the live bus
#   make fuzz       libFuzzer targets (FUZZ_SECONDS of CPU each, default 600; FUZZ_JOBS at once)
#   make deps       only the set-up: Debian packages, .venv/, the multicast route
#   make clean
# Variables: SAN=1 builds (into build/san/) and tests with AddressSanitizer and
# UndefinedBehaviorSanitizer; WERROR=1 (set by CI) turns warnings into errors.
#
# Layout the rules below discover by themselves, so adding a file needs no edit here:
#   lib/<module>/*.c|*.cpp   -> build/lib/libauv.a (one static library; the linker takes what a program uses)
#   procs/<name>/*.c|*.cpp   -> build/bin/auv-<name>        (what runs on the vehicle, the simulator, the log writer)
#   tools/<name>/*.c|*.cpp   -> build/bin/auv-<name>        (programs for the engineer: config, script, vision, ...)
#   bench/<name>/main.c|.cpp -> build/bin/auv-bench-<name>  (benchmark programs; bench/<name>/run drives them)
#   test/unit/*_test.c|cpp   -> build/test/<name> (one cmocka program per file)
#   test/fuzz/fuzz_*.c|cpp   -> build/fuzz/<name> (clang, -fsanitize=fuzzer)
#   lcmtypes/*.lcm           -> build/gen/{c,cpp,python,java} and build/share/auv-lcmtypes.jar

SHELL := /bin/bash
.DEFAULT_GOAL := all
TOP := $(abspath .)

ifeq ($(SAN),1)
BUILD := build/san
SANFLAGS := -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
else
BUILD := build
SANFLAGS :=
endif

CC  := gcc
CXX := g++
PKGS := lcm glib-2.0 libmodbus opencv4 eigen3 cmocka
# System headers as -isystem so their warnings never fail our build.
PKG_CFLAGS = $(patsubst -I%,-isystem %,$(shell pkg-config --cflags $(PKGS) 2>/dev/null))
OPENCV_LIBS := -lopencv_videoio -lopencv_imgcodecs -lopencv_imgproc -lopencv_core
# lib/proc wraps liblcm's subscribe and publish (the journal and its replay, lib/proc/proc.h).
LCM_WRAP := -Wl,--wrap=lcm_subscribe,--wrap=lcm_unsubscribe,--wrap=lcm_publish
LDLIBS = $(LCM_WRAP) -Wl,--as-needed $(OPENCV_LIBS) -lmodbus -llcm -lglib-2.0 -lz -lcmocka -lutil -lpthread -lm

# One warning list for C and C++.
WARN := -Wall -Wextra -Wshadow -Wformat=2 -Wundef -Wpointer-arith -Wwrite-strings \
        -Wmissing-declarations -Wcast-align -Wnull-dereference -Wdouble-promotion
ifeq ($(WERROR),1)
WARN += -Werror
endif
OPT ?= -O2 -g
# One short line a step (`CC lib/pd0/pd0_frame.c`); V=1 prints the full commands.
ifeq ($(V),1)
Q :=
say :=
else
Q := @
say = @printf '  %-5s %s\n' '$(1)' '$(2)';
endif
CPPFLAGS := -D_DEFAULT_SOURCE -D_GNU_SOURCE -Ilib -I$(BUILD)/gen/c -I$(BUILD)/gen/cpp -MMD -MP
CFLAGS   := -std=c11 $(OPT) $(WARN) $(SANFLAGS)
CXXFLAGS := -std=c++17 $(OPT) $(WARN) $(SANFLAGS)
LDFLAGS  := $(SANFLAGS)

VENV   := $(TOP)/.venv
PYTHON := $(VENV)/bin/python
LCM_JAR := /usr/share/java/lcm.jar
export AUV_BUILD := $(TOP)/$(BUILD)
export PYTHONPATH := $(TOP)/$(BUILD)/gen/python:$(TOP)/script/lib

# ---------------------------------------------------------------- sources
LCMTYPES  := $(wildcard lcmtypes/*.lcm)
GEN_STAMP := $(BUILD)/gen/.stamp
GEN_C     = $(patsubst lcmtypes/%.lcm,$(BUILD)/gen/c/auv_%.c,$(LCMTYPES))
LIB_SRC   := $(wildcard lib/*/*.c lib/*/*.cpp)
LIB_OBJ   := $(patsubst %,$(BUILD)/obj/%.o,$(LIB_SRC)) \
             $(patsubst lcmtypes/%.lcm,$(BUILD)/obj/gen/auv_%.c.o,$(LCMTYPES)) $(BUILD)/obj/gen/auv_wire_check.c.o
LIBAUV    := $(BUILD)/lib/libauv.a
# Every program is a folder: its name -> its sources. Vehicle processes and tools are
# auv-<name>; a benchmark's program is auv-bench-<name> (only its main.c or main.cpp and
# what sits beside it that is not a driver script).
PROCS     := $(sort $(notdir $(patsubst %/,%,$(dir $(wildcard procs/*/*.c procs/*/*.cpp)))))
TOOLS     := $(sort $(notdir $(patsubst %/,%,$(dir $(wildcard tools/*/*.c tools/*/*.cpp)))))
BENCHES   := $(sort $(notdir $(patsubst %/,%,$(dir $(wildcard bench/*/main.c bench/*/main.cpp)))))
BINS      := $(addprefix $(BUILD)/bin/auv-,$(PROCS) $(TOOLS)) $(addprefix $(BUILD)/bin/auv-bench-,$(BENCHES))
TEST_SRC  := $(wildcard test/unit/*_test.c test/unit/*_test.cpp)
TESTS     := $(patsubst test/unit/%,$(BUILD)/test/%,$(basename $(TEST_SRC)))
FUZZ_SRC  := $(wildcard test/fuzz/fuzz_*.c test/fuzz/fuzz_*.cpp)
FUZZERS   := $(patsubst test/fuzz/%,build/fuzz/%,$(basename $(FUZZ_SRC)))
JAR       := $(BUILD)/share/auv-lcmtypes.jar
LOGGER_QUEUE := $(BUILD)/lib/auv-logger-queue.so
UVC_EMU   := $(BUILD)/lib/auv-uvc-emu.so

.PHONY: all build-all deps test test-unit test-py run bench-lcm spy fuzz fuzz-build clean \
        bench-vm bench-control bench-sim bench-vision bench-sensors bench-load bench-replay valgrind replay plot sweep test-faults \
        topside bench-topside preflight

# Public targets run the set-up, then a second make that sees the installed
# packages when it parses (pkg-config is read then).
all test test-unit test-py plot sweep run bench-lcm bench-vm bench-control bench-sim bench-vision bench-sensors bench-load \
  bench-replay valgrind spy fuzz replay test-faults topside bench-topside preflight: deps
deps:
	@script/deps
all:
	@$(MAKE) --no-print-directory build-all

build-all: $(GEN_STAMP) $(LIBAUV) $(BINS) $(TESTS) $(JAR) $(LOGGER_QUEUE) $(UVC_EMU)

# ---------------------------------------------------------------- message types
# One generator for every language: Debian's lcm-gen, the same version as liblcm.
# script/gen-lcm-check then adds a bounds check of the wire format to the C decoders,
# which trust the lengths inside a message (a malformed one would crash a process).
$(GEN_STAMP): $(LCMTYPES) script/gen-lcm-check
	@rm -rf $(BUILD)/gen && mkdir -p $(BUILD)/gen/c $(BUILD)/gen/cpp $(BUILD)/gen/python $(BUILD)/gen/java
	$(call say,GEN,$(BUILD)/gen from lcmtypes/)
	$(Q)/usr/bin/lcm-gen -c --c-cpath $(BUILD)/gen/c --c-hpath $(BUILD)/gen/c $(LCMTYPES)
	$(Q)python3 script/gen-lcm-check $(BUILD)/gen/c $(LCMTYPES)
	$(Q)/usr/bin/lcm-gen -x --cpp-hpath $(BUILD)/gen/cpp $(LCMTYPES)
	$(Q)/usr/bin/lcm-gen -p --ppath $(BUILD)/gen/python $(LCMTYPES)
	$(Q)/usr/bin/lcm-gen -j --jpath $(BUILD)/gen/java $(LCMTYPES)
	@touch $@

$(JAR): $(GEN_STAMP)
	@mkdir -p $(BUILD)/gen/classes $(dir $@)
	$(call say,JAVA,$@)javac -nowarn -d $(BUILD)/gen/classes -cp $(LCM_JAR) $(BUILD)/gen/java/auv/*.java
	$(Q)jar cf $@ -C $(BUILD)/gen/classes .

# Generated C is not ours: compiled without the warning list.
$(BUILD)/obj/gen/%.c.o: $(GEN_STAMP)
	@mkdir -p $(dir $@)
	$(call say,CC,$(BUILD)/gen/c/$*.c)$(CC) -std=c11 $(OPT) $(SANFLAGS) $(CPPFLAGS) $(PKG_CFLAGS) -c $(BUILD)/gen/c/$*.c -o $@

# ---------------------------------------------------------------- objects
$(BUILD)/obj/%.c.o: %.c | $(GEN_STAMP)
	@mkdir -p $(dir $@)
	$(call say,CC,$<)$(CC) $(CPPFLAGS) $(PKG_CFLAGS) $(CFLAGS) -c $< -o $@
$(BUILD)/obj/%.cpp.o: %.cpp | $(GEN_STAMP)
	@mkdir -p $(dir $@)
	$(call say,CXX,$<)$(CXX) $(CPPFLAGS) $(PKG_CFLAGS) $(CXXFLAGS) -c $< -o $@

$(LIBAUV): $(LIB_OBJ)
	@mkdir -p $(dir $@)
	@rm -f $@
	$(call say,AR,$@)ar rcs $@ $^

# A program is every source in its folder, linked with g++ (some modules are C++).
# $(1): the folder, $(2): the program's name.
define PROGRAM_RULE
$(BUILD)/bin/$(2): $(patsubst %,$(BUILD)/obj/%.o,$(wildcard $(1)/*.c $(1)/*.cpp)) $(LIBAUV)
	@mkdir -p $$(dir $$@)
	$$(call say,LINK,$$@)$(CXX) $(LDFLAGS) -o $$@ $$^ $(LDLIBS)
endef
$(foreach p,$(PROCS),$(eval $(call PROGRAM_RULE,procs/$(p),auv-$(p))))
$(foreach p,$(TOOLS),$(eval $(call PROGRAM_RULE,tools/$(p),auv-$(p))))
$(foreach p,$(BENCHES),$(eval $(call PROGRAM_RULE,bench/$(p),auv-bench-$(p))))

# Preloaded into lcm-logger (a program not built here): never with the sanitizers, whose
# runtime must come first in a process.
$(LOGGER_QUEUE): procs/logwriter/logger_queue/logger_queue.c
	@mkdir -p $(dir $@)
	$(call say,CC,$<)$(CC) -std=c11 $(OPT) $(WARN) $(CPPFLAGS) -fPIC -shared -o $@ $< -ldl -llcm

# The emulated UVC camera the camera tests preload (test/emu/uvc_camera.c): test code,
# never with the sanitizers (their runtime must come first in a process).
$(UVC_EMU): test/emu/uvc_camera.c
	@mkdir -p $(dir $@)
	$(call say,CC,$<)$(CC) -std=c11 $(OPT) $(WARN) -D_GNU_SOURCE -fPIC -shared -o $@ $< -ldl

$(BUILD)/test/%: $(BUILD)/obj/test/unit/%.c.o $(LIBAUV)
	@mkdir -p $(dir $@)
	$(call say,LINK,$@)$(CXX) $(LDFLAGS) -o $@ $^ $(LDLIBS)
$(BUILD)/test/%: $(BUILD)/obj/test/unit/%.cpp.o $(LIBAUV)
	@mkdir -p $(dir $@)
	$(call say,LINK,$@)$(CXX) $(LDFLAGS) -o $@ $^ $(LDLIBS)

# The test programs' objects are kept (make would delete them as intermediates and
# rebuild them on every make).
.SECONDARY: $(patsubst test/unit/%,$(BUILD)/obj/test/unit/%.o,$(TEST_SRC))

-include $(shell find $(BUILD)/obj -name '*.d' 2>/dev/null)

# ---------------------------------------------------------------- tests
# script/run-tests runs every C test program and the pytest suites and prints one total.
test:
	@$(MAKE) --no-print-directory build-all
	@$(PYTHON) script/run-tests --build $(BUILD)

# Parts of make test: the C unit tests alone, the pytest suites alone (PYTEST="-k name"
# narrows them), the fault suite alone (test/py/faults on the simulator).
test-unit:
	@$(MAKE) --no-print-directory build-all
	@$(PYTHON) script/run-tests --build $(BUILD) --only c
test-py:
	@$(MAKE) --no-print-directory build-all
	@$(PYTHON) script/run-tests --build $(BUILD) --only py $(PYTEST)
test-faults:
	@$(MAKE) --no-print-directory build-all
	@$(PYTHON) script/run-tests --build $(BUILD) --only py test/py/faults

# ---------------------------------------------------------------- benchmarks and tools
bench-lcm:
	@$(MAKE) --no-print-directory build-all
	$(BUILD)/bin/auv-bench-lcm --count 10000

# The simulated mission, end to end (script/auv-run is the supervisor).
# Four times real time by default: the whole mission in about a minute and a half.
# CONFIG=config/vehicle.conf runs on the vehicle (docs/vehicle.md): a configuration without
# the simulator runs in real time unless WARP is given (which auv-run then refuses).
WARP ?= 4
MISSION ?= script/missions/demo.auv
RUN_CONFIG = $(or $(CONFIG),config/sim.conf)
run:
	@$(MAKE) --no-print-directory build-all
	@warp='$(WARP)'; \
	if [ '$(origin WARP)' != 'command line' ] && \
	   ! $(BUILD)/bin/auv-config '$(RUN_CONFIG)' --get devices.sim 2>/dev/null | grep -q '"on"'; then warp=1; fi; \
	echo "$(PYTHON) script/auv-run --config $(RUN_CONFIG) --mission $(MISSION) --warp $$warp"; \
	$(PYTHON) script/auv-run --config '$(RUN_CONFIG)' --mission '$(MISSION)' --warp $$warp

# The configured devices checked before a dive, no mission (script/auv-run --preflight,
# docs/preflight.md): CONFIG=config/vehicle.conf on the vehicle; real time unless WARP= is given.
preflight:
	@$(MAKE) --no-print-directory build-all
	$(PYTHON) script/auv-run --preflight --config $(or $(CONFIG),config/sim.conf)$(if $(filter command line,$(origin WARP)), --warp $(WARP))

# Plays a recorded run into one fresh process alone (PROC=, default behavior): identical,
# or the first difference (script/auv-replay, docs/running.md).
PROC ?= behavior
replay:
	@test -n "$(LOG)" || { echo "usage: make replay LOG=logs/<run>/mission.lcmlog [PROC=behavior|propulsion|depth|dvl|altimeter|acoustics|dac|front|down]"; exit 2; }
	@$(MAKE) --no-print-directory build-all
	$(PYTHON) script/auv-replay --proc $(PROC) $(LOG)

# The picture of a run (what auv-run draws at the end): make plot RUN=logs/<run>
plot:
	@test -n "$(RUN)" || { echo "usage: make plot RUN=logs/<run>  (writes logs/<run>/mission.png)"; exit 2; }
	@test -f "$(RUN)/mission.lcmlog" || { echo "make plot: $(RUN)/mission.lcmlog does not exist"; exit 2; }
	$(PYTHON) script/auv-plot $(RUN)/mission.lcmlog -o $(RUN)/mission.png --config $(or $(CONFIG),config/sim.conf)

# Missions over N randomized worlds (script/auv-sweep, docs/sweep.md).
N ?= 100
JOBS ?= 1
SEED ?= 1
sweep:
	@$(MAKE) --no-print-directory build-all
	$(PYTHON) script/auv-sweep --n $(N) --jobs $(JOBS) --seed $(SEED) --config $(or $(CONFIG),config/sim.conf) --warp $(WARP)

bench-vm:
	@$(MAKE) --no-print-directory build-all
	$(PYTHON) bench/vm/run $(BUILD)/bin/auv-script
	bench/vm-call/run --build $(BUILD)

spy:
	@$(MAKE) --no-print-directory build-all
	script/auv-spy

# The topside console on the live bus (docs/topside.md): http://127.0.0.1:8470/
topside:
	@$(MAKE) --no-print-directory build-all
	$(PYTHON) script/auv-topside

# Each benchmark is a program in bench/<name>/run, given the build folder.
bench-control bench-sim bench-vision bench-sensors bench-load bench-topside bench-replay:
	@$(MAKE) --no-print-directory build-all
	$(PYTHON) bench/$(subst bench-,,$@)/run --build $(BUILD)
# The demo mission with our processes under valgrind's memcheck (script/valgrind-mission).
valgrind:
	@$(MAKE) --no-print-directory build-all
	$(PYTHON) script/valgrind-mission --build $(BUILD)

# ---------------------------------------------------------------- fuzzing
# The whole library again, built by clang with the fuzzer's coverage and ASan/UBSan,
# into build/fuzz/libauv-fuzz.a; each target links it with libFuzzer's main.
# FUZZ_SECONDS of CPU time each (script/fuzz-run), FUZZ_JOBS at once; FUZZ=name runs
# one target; new inputs go to build/fuzz/new/, those adding coverage into test/fuzz/corpus/.
FUZZ_SECONDS ?= 600
FUZZ_JOBS ?= 1
FUZZ ?=
FUZZ_SAN := -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
FUZZ_CPPFLAGS = -D_DEFAULT_SOURCE -D_GNU_SOURCE -Ilib -Ibuild/gen/c -Ibuild/gen/cpp -MMD -MP $(PKG_CFLAGS)
-include $(shell find build/fuzz/obj -name '*.d' 2>/dev/null)
FUZZ_OBJ := $(patsubst %,build/fuzz/obj/%.o,$(LIB_SRC)) \
            $(patsubst lcmtypes/%.lcm,build/fuzz/obj/gen/auv_%.c.o,$(LCMTYPES)) build/fuzz/obj/gen/auv_wire_check.c.o
FUZZ_RUN := $(if $(FUZZ),$(addprefix build/fuzz/fuzz_,$(FUZZ)),$(FUZZERS))
fuzz:
	@$(MAKE) --no-print-directory BUILD=build $(GEN_STAMP)
	@$(MAKE) --no-print-directory fuzz-build
	@FUZZ_JOBS=$(FUZZ_JOBS) script/fuzz-run $(FUZZ_SECONDS) $(FUZZ_RUN)
fuzz-build: $(FUZZERS)
build/fuzz/obj/%.c.o: %.c | $(GEN_STAMP)
	@mkdir -p $(dir $@)
	clang -std=c11 -g -O1 $(FUZZ_SAN) $(FUZZ_CPPFLAGS) -c $< -o $@
build/fuzz/obj/%.cpp.o: %.cpp | $(GEN_STAMP)
	@mkdir -p $(dir $@)
	clang++ -std=c++17 -g -O1 $(FUZZ_SAN) $(FUZZ_CPPFLAGS) -c $< -o $@
build/fuzz/obj/gen/%.c.o: $(GEN_STAMP)
	@mkdir -p $(dir $@)
	clang -std=c11 -g -O1 $(FUZZ_SAN) $(FUZZ_CPPFLAGS) -c build/gen/c/$*.c -o $@
build/fuzz/libauv-fuzz.a: $(FUZZ_OBJ)
	@rm -f $@
	ar rcs $@ $^
# fuzz_lcm_handlers hosts the processes themselves: their sources built again
# for the fuzzer, each main() renamed auv_main_<process>.
FUZZ_HOSTED := acoustics behavior camera dac depth dvl propulsion sim arming
FUZZ_HOSTED_OBJ := $(foreach n,$(FUZZ_HOSTED),$(patsubst %,build/fuzz/obj/%.o,$(wildcard procs/$(n)/*.c procs/$(n)/*.cpp)))
build/fuzz/obj/procs/%.c.o: procs/%.c | $(GEN_STAMP)
	@mkdir -p $(dir $@)
	clang -std=c11 -g -O1 $(FUZZ_SAN) $(FUZZ_CPPFLAGS) -Dmain=auv_main_$(subst -,_,$(firstword $(subst /, ,$*))) -c $< -o $@
build/fuzz/obj/procs/%.cpp.o: procs/%.cpp | $(GEN_STAMP)
	@mkdir -p $(dir $@)
	clang++ -std=c++17 -g -O1 $(FUZZ_SAN) $(FUZZ_CPPFLAGS) -Dmain=auv_main_$(subst -,_,$(firstword $(subst /, ,$*))) \
	  -include test/fuzz/hosted_main.h -c $< -o $@
# It has its own main (it starts the processes, then calls LLVMFuzzerRunDriver).
FUZZ_NO_MAIN = $(shell clang --print-resource-dir)/lib/linux/libclang_rt.fuzzer_no_main-$(shell uname -m).a
build/fuzz/fuzz_lcm_handlers: build/fuzz/obj/test/fuzz/fuzz_lcm_handlers.c.o $(FUZZ_HOSTED_OBJ) build/fuzz/libauv-fuzz.a
	clang++ -fsanitize=fuzzer-no-link,address,undefined -o $@ $^ $(FUZZ_NO_MAIN) $(LDLIBS)
build/fuzz/%: build/fuzz/obj/test/fuzz/%.c.o build/fuzz/libauv-fuzz.a
	clang++ -fsanitize=fuzzer,address,undefined -o $@ $^ $(LDLIBS)
build/fuzz/%: build/fuzz/obj/test/fuzz/%.cpp.o build/fuzz/libauv-fuzz.a
	clang++ -fsanitize=fuzzer,address,undefined -o $@ $^ $(LDLIBS)

clean:
	rm -rf build
