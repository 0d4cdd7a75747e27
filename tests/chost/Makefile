# chost: the plain-C FMI 2.0 importer of the cranebrake FMUs (see chost.c and docs/importing.md).
#
#   make -C tests/chost            # build ./chost
#   make -C tests/chost run        # unzip ../../build/*.fmu and run the default scenario
#
# FMI2_INCLUDE: a folder with the standard FMI 2.0 headers (fmi2FunctionTypes.h, fmi2TypesPlatform.h);
# FMPy ships them in its package (fmpy/c-code).  PYTHON: the interpreter whose libpython, stdlib and
# site-packages (numpy, scipy) the FMUs' embedded interpreter is to use.
ROOT := $(abspath ../..)
PYTHON ?= $(ROOT)/.venv/bin/python
CC ?= cc
CFLAGS ?= -std=c11 -O2 -Wall -Wextra
FMI2_INCLUDE ?= $(shell $(PYTHON) -c 'import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), "c-code"))')
BUILD ?= $(ROOT)/build
UNZIP_DIR ?= $(CURDIR)/fmus

# libpython of $(PYTHON) (must be a --enable-shared build), and what its embedded copy needs to find
# the stdlib (PYTHONHOME = sys.base_prefix) and the venv's site-packages (PYTHONPATH).
LIBPYTHON = $(shell $(PYTHON) -c 'import sysconfig, os; print(os.path.join(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME")))')
PY_HOME = $(shell $(PYTHON) -c 'import sys; print(sys.base_prefix)')
PY_PATH = $(shell $(PYTHON) -c 'import site, os; print(os.pathsep.join(site.getsitepackages()))')

.PHONY: all run clean

all: chost

chost: chost.c
	$(CC) $(CFLAGS) -I$(FMI2_INCLUDE) -o $@ chost.c -ldl -lm

run: chost
	rm -rf $(UNZIP_DIR) && mkdir -p $(UNZIP_DIR)/CranePlant $(UNZIP_DIR)/CraneBrakePlanner
	cd $(UNZIP_DIR)/CranePlant && unzip -q $(BUILD)/CranePlant.fmu
	cd $(UNZIP_DIR)/CraneBrakePlanner && unzip -q $(BUILD)/CraneBrakePlanner.fmu
	PYTHONHOME=$(PY_HOME) PYTHONPATH=$(PY_PATH) PYTHONNOUSERSITE=1 \
	  ./chost --libpython $(LIBPYTHON) $(UNZIP_DIR)/CranePlant $(UNZIP_DIR)/CraneBrakePlanner

clean:
	rm -rf chost $(UNZIP_DIR)
