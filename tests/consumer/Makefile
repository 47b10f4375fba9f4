# A plain-Makefile consumer of the installed package through pkg-config, without CMake:
#   PKG_CONFIG_PATH=<prefix>/lib/<arch>/pkgconfig make -f Makefile SRC=<this folder> OUT=<dir>
# Built and run by the test suite (consumer/find_package, after the CMake consumer).
SRC ?= .
OUT ?= .
CXX ?= c++

$(OUT)/fit_circle_pc: $(SRC)/fit_circle.cpp
	$(CXX) -std=c++20 -O2 $(shell pkg-config --cflags ukmd-autodiff) $< -o $@ $(shell pkg-config --libs ukmd-autodiff)
