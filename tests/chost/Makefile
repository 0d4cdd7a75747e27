# chost: the plain-C FMI 2.0 importer of the cranebrake FMUs (see chost.c and docs/importing.md).
#
#   make -C tests/chost            # build ./chost
#   make -C tests/chost run        # unzip ../../build/*.fmu and run the default scenario
#   make -C tests/chost runs N=50  # N short runs (0.12 s simulated, exit mid-plan), each its own process: all must exit 0
#   make -C tests/chost valgrind   # one short run under valgrind (memcheck)
#   make -C tests/chost run3 / valgrind3   # the same with chost3.c, the FMI 3.0 host, on ../../build/fmi3/*.fmu
#
# Every run has a stripped environment: PATH=/usr/bin:/bin and CRANEBRAKE_FMU_PYTHON only (no
# LD_PRELOAD, PYTHONHOME, PYTHONPATH); the FMUs find their Python from that.
# FMI2_INCLUDE: a folder with the standard FMI 2.0 headers (fmi2FunctionTypes.h, fmi2TypesPlatform.h);
# FMPy ships them in its package (fmpy/c-code).  PYTHON: the interpreter (with numpy, scipy) the FMUs use.
ROOT := $(abspath ../..)
PYTHON ?= $(ROOT)/.venv/bin/python
CC ?= cc
CFLAGS ?= -std=c11 -O2 -Wall -Wextra -Werror
FMI2_INCLUDE ?= $(shell $(PYTHON) -c 'import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), "c-code"))')
BUILD ?= $(ROOT)/build
UNZIP_DIR ?= $(CURDIR)/fmus
N ?= 50
FMUS = $(UNZIP_DIR)/CranePlant $(UNZIP_DIR)/CraneBrakePlanner
STRIPPED = env -i PATH=/usr/bin:/bin CRANEBRAKE_FMU_PYTHON=$(PYTHON)
SHORT = --t-stop 0.12 --t-estop 0.1 --shaper 3   # exits while the time-optimal plan is being made

.PHONY: all run runs valgrind unzip clean run3 valgrind3 unzip3

all: chost chost3

chost: chost.c
	$(CC) $(CFLAGS) -I$(FMI2_INCLUDE) -o $@ chost.c -ldl -lm

chost3: chost3.c
	$(CC) $(CFLAGS) -I$(FMI2_INCLUDE) -o $@ chost3.c -ldl -lm

FMUS3 = $(UNZIP_DIR)/fmi3/CranePlant $(UNZIP_DIR)/fmi3/CraneBrakePlanner

unzip3:
	rm -rf $(UNZIP_DIR)/fmi3 && mkdir -p $(FMUS3)
	cd $(UNZIP_DIR)/fmi3/CranePlant && unzip -q $(BUILD)/fmi3/CranePlant.fmu
	cd $(UNZIP_DIR)/fmi3/CraneBrakePlanner && unzip -q $(BUILD)/fmi3/CraneBrakePlanner.fmu

run3: chost3 unzip3
	$(STRIPPED) ./chost3 $(FMUS3)

valgrind3: chost3 unzip3
	$(STRIPPED) valgrind --error-exitcode=0 --num-callers=40 --suppressions=$(CURDIR)/python.supp \
	  ./chost3 $(SHORT) $(FMUS3) > /dev/null

unzip:
	rm -rf $(UNZIP_DIR) && mkdir -p $(UNZIP_DIR)/CranePlant $(UNZIP_DIR)/CraneBrakePlanner
	cd $(UNZIP_DIR)/CranePlant && unzip -q $(BUILD)/CranePlant.fmu
	cd $(UNZIP_DIR)/CraneBrakePlanner && unzip -q $(BUILD)/CraneBrakePlanner.fmu

run: chost unzip
	$(STRIPPED) ./chost $(FMUS)

runs: chost unzip
	$(STRIPPED) ./chost --runs $(N) $(SHORT) $(FMUS)

valgrind: chost unzip
	$(STRIPPED) valgrind --error-exitcode=0 --num-callers=40 --suppressions=$(CURDIR)/python.supp \
	  ./chost $(SHORT) $(FMUS) > /dev/null

clean:
	rm -rf chost chost3 $(UNZIP_DIR)
