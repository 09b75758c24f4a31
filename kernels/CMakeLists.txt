cmake_minimum_required(VERSION 3.18...3.31)
project(nldob_kernels LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module NumPy)

# The cmeel prefixes of pin, cmeel-eigen and cmeel-urdfdom-headers: every "cmeel.prefix" on the path of the
# interpreter that builds (pip's isolated build environment, or the target one with --no-build-isolation).
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c
          "import os, sys; print(';'.join(p + '/cmeel.prefix' for p in sys.path if os.path.isdir(p + '/cmeel.prefix')))"
  OUTPUT_VARIABLE CMEEL_PREFIXES OUTPUT_STRIP_TRAILING_WHITESPACE)
message(STATUS "cmeel prefixes: ${CMEEL_PREFIXES}")
list(APPEND CMAKE_PREFIX_PATH ${CMEEL_PREFIXES})

find_package(pinocchio REQUIRED)
find_package(Boost REQUIRED COMPONENTS python311)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE)
find_package(nanobind CONFIG REQUIRED)

# One small translation unit: it calls the ABA instantiated in libpinocchio_default (the one pin.aba calls),
# instantiating no Pinocchio algorithm itself. No -ffast-math and no FMA contraction, so that the
# elementwise arithmetic rounds as numpy's does.
nanobind_add_module(_core NB_STATIC src/core.cpp src/ndob.cpp src/exact.cpp src/update.cpp src/momentum.cpp src/kalman.cpp
                     src/higher_order.cpp src/sliding_mode.cpp)
target_link_libraries(_core PRIVATE pinocchio::pinocchio_default Boost::python311 Python::NumPy)  # NumPy: update.cpp's arrays
target_compile_options(_core PRIVATE -ffp-contract=off)
# Find libpinocchio_default and libboost_python next to pin's own at run time.
set_target_properties(_core PROPERTIES INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib" BUILD_WITH_INSTALL_RPATH ON)
install(TARGETS _core LIBRARY DESTINATION nldob_kernels)
